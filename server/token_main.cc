// topos-token: makes a bearer token for topos-server's --credentials-file.
//
//   topos-token ID
//
// prints the token (give it to the robot or operator; it is shown once and
// stored nowhere) on stdout, and on stderr the TokenHash entry to paste into
// a principal of the credentials file (proto/topos/v1/credentials.proto).
#include <iostream>
#include <string>

#include "google/protobuf/text_format.h"
#include "server/credentials.h"

int main(int argc, char** argv) {
  if (argc != 2 || std::string(argv[1]) == "--help" || std::string(argv[1]) == "-h") {
    std::cerr << "usage: topos-token ID   (ID: 1-64 of [A-Za-z0-9_-], unique in the file)\n"
                 "prints the token on stdout and its credentials-file entry on stderr\n";
    return argc == 2 ? 0 : 2;
  }
  absl::StatusOr<topos::server::NewToken> made = topos::server::MakeToken(argv[1]);
  if (!made.ok()) {
    std::cerr << "topos-token: " << made.status().message() << "\n";
    return 2;
  }
  google::protobuf::TextFormat::Printer printer;
  printer.SetSingleLineMode(true);
  std::string entry;
  printer.PrintToString(made->hash, &entry);
  std::cout << made->token << std::endl;
  std::cerr << "token { " << entry << "}\n";
  return 0;
}
