// Runs a command line through /bin/sh for tests that drive other programs
// (node scripts, command-line tools).
#ifndef TOPOS_TESTS_SUPPORT_SHELL_COMMAND_H_
#define TOPOS_TESTS_SUPPORT_SHELL_COMMAND_H_

#include <string>

namespace topos::testing {

// Runs `command` (its stderr joins its stdout, which is appended to
// `output`) and returns its exit code; -1 when it could not be started or
// did not exit normally.
int RunShellCommand(const std::string& command, std::string* output);

}  // namespace topos::testing

#endif  // TOPOS_TESTS_SUPPORT_SHELL_COMMAND_H_
