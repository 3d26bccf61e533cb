#include "tests/server/prometheus_lint.h"

#include <arpa/inet.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <sys/time.h>
#include <unistd.h>

#include <cmath>
#include <cstdlib>
#include <sstream>

#include "absl/strings/ascii.h"
#include "absl/strings/match.h"
#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_join.h"
#include "absl/strings/str_split.h"

namespace topos::testing {
namespace {

// The exposition format's name grammars, [a-zA-Z_:][a-zA-Z0-9_:]* for metrics and
// [a-zA-Z_][a-zA-Z0-9_]* for labels. Written out rather than as std::regex: GCC 12
// warns (maybe-uninitialized, an error under -Werror) inside <regex> in the ASan build.
bool IsNameChar(char c, bool first, bool colon_allowed) {
  if (absl::ascii_isalpha(static_cast<unsigned char>(c)) || c == '_') return true;
  if (c == ':') return colon_allowed;
  return !first && absl::ascii_isdigit(static_cast<unsigned char>(c));
}
bool IsName(const std::string& name, bool colon_allowed) {
  if (name.empty()) return false;
  for (size_t i = 0; i < name.size(); ++i) {
    if (!IsNameChar(name[i], i == 0, colon_allowed)) return false;
  }
  return true;
}
bool IsMetricName(const std::string& name) { return IsName(name, /*colon_allowed=*/true); }
bool IsLabelName(const std::string& name) { return IsName(name, /*colon_allowed=*/false); }

bool ParseValue(const std::string& text, double* value) {
  if (text == "+Inf" || text == "Inf") {
    *value = HUGE_VAL;
    return true;
  }
  if (text == "-Inf") {
    *value = -HUGE_VAL;
    return true;
  }
  if (text == "NaN") {
    *value = std::nan("");
    return true;
  }
  return absl::SimpleAtod(text, value);
}

// `name{a="x",b="y"} value [timestamp]`.
absl::StatusOr<PrometheusSample> ParseSample(const std::string& line) {
  PrometheusSample sample;
  size_t i = 0;
  while (i < line.size() && line[i] != '{' && line[i] != ' ') ++i;
  sample.name = line.substr(0, i);
  if (i < line.size() && line[i] == '{') {
    ++i;
    while (i < line.size() && line[i] != '}') {
      const size_t eq = line.find('=', i);
      if (eq == std::string::npos || eq + 1 >= line.size() || line[eq + 1] != '"') {
        return absl::InvalidArgumentError("a label without =\"value\"");
      }
      const std::string name = line.substr(i, eq - i);
      std::string value;
      size_t j = eq + 2;
      for (; j < line.size() && line[j] != '"'; ++j) {
        if (line[j] == '\\' && j + 1 < line.size()) {
          ++j;
          value += line[j] == 'n' ? '\n' : line[j];
        } else {
          value += line[j];
        }
      }
      if (j >= line.size()) return absl::InvalidArgumentError("an unterminated label value");
      if (!sample.labels.emplace(name, value).second) {
        return absl::InvalidArgumentError(absl::StrCat("label ", name, " twice"));
      }
      i = j + 1;
      if (i < line.size() && line[i] == ',') ++i;
    }
    if (i >= line.size()) return absl::InvalidArgumentError("labels without a closing }");
    ++i;
  }
  std::vector<std::string> rest =
      absl::StrSplit(absl::StripAsciiWhitespace(line.substr(i)), ' ', absl::SkipEmpty());
  if (rest.empty() || rest.size() > 2 || !ParseValue(rest[0], &sample.value)) {
    return absl::InvalidArgumentError("no valid value after the name and labels");
  }
  return sample;
}

// Whether sample `name` belongs to family `family` of type `type`.
bool BelongsTo(const std::string& name, const std::string& family, const std::string& type) {
  if (name == family) return type != "histogram";
  if (type == "histogram") {
    return name == family + "_bucket" || name == family + "_sum" || name == family + "_count";
  }
  if (type == "summary") return name == family + "_sum" || name == family + "_count";
  return false;
}

std::string SeriesKey(const PrometheusSample& sample, bool without_le) {
  std::vector<std::string> parts = {sample.name};
  for (const auto& [name, value] : sample.labels) {
    if (without_le && name == "le") continue;
    parts.push_back(absl::StrCat(name, "=", value));
  }
  return absl::StrJoin(parts, ",");
}

bool StartsWithAny(const std::string& name, const std::vector<std::string>& prefixes) {
  for (const std::string& prefix : prefixes) {
    if (absl::StartsWith(name, prefix)) return true;
  }
  return false;
}

void LintHistogram(const PrometheusFamily& family, std::vector<std::string>* problems) {
  // Per label set (without le): buckets in order, then _sum and _count.
  struct Series {
    std::vector<std::pair<double, double>> buckets;  // (le, cumulative count)
    bool has_sum = false;
    bool has_count = false;
    double count = 0;
    bool le_parse_error = false;
  };
  std::map<std::string, Series> series;
  for (const PrometheusSample& sample : family.samples) {
    PrometheusSample base = sample;
    base.name = family.name;
    Series& s = series[SeriesKey(base, /*without_le=*/true)];
    if (sample.name == family.name + "_bucket") {
      auto le = sample.labels.find("le");
      double bound = 0;
      if (le == sample.labels.end() || !ParseValue(le->second, &bound)) {
        s.le_parse_error = true;
        continue;
      }
      s.buckets.emplace_back(bound, sample.value);
    } else if (sample.name == family.name + "_sum") {
      s.has_sum = true;
    } else if (sample.name == family.name + "_count") {
      s.has_count = true;
      s.count = sample.value;
    }
  }
  for (const auto& [key, s] : series) {
    const std::string where = absl::StrCat("histogram ", key);
    if (s.le_parse_error) problems->push_back(where + ": a bucket without a numeric le");
    if (s.buckets.empty()) {
      problems->push_back(where + ": no _bucket samples");
      continue;
    }
    for (size_t i = 1; i < s.buckets.size(); ++i) {
      if (!(s.buckets[i].first > s.buckets[i - 1].first)) {
        problems->push_back(where + ": le bounds not increasing");
      }
      if (s.buckets[i].second < s.buckets[i - 1].second) {
        problems->push_back(where + ": bucket counts not cumulative (they decrease)");
      }
    }
    if (!std::isinf(s.buckets.back().first) || s.buckets.back().first < 0) {
      problems->push_back(where + ": the last bucket is not le=\"+Inf\"");
    }
    if (!s.has_sum) problems->push_back(where + ": no _sum");
    if (!s.has_count) {
      problems->push_back(where + ": no _count");
    } else if (s.count != s.buckets.back().second) {
      problems->push_back(where + ": _count differs from the +Inf bucket");
    }
  }
}

}  // namespace

absl::StatusOr<std::map<std::string, PrometheusFamily>> ParsePrometheusText(
    const std::string& text) {
  std::map<std::string, PrometheusFamily> families;
  std::string current;
  int line_number = 0;
  for (absl::string_view raw : absl::StrSplit(text, '\n')) {
    ++line_number;
    const std::string line(absl::StripTrailingAsciiWhitespace(raw));
    if (line.empty()) continue;
    if (line[0] == '#') {
      std::vector<std::string> parts = absl::StrSplit(line, absl::MaxSplits(' ', 3));
      if (parts.size() < 3 || (parts[1] != "HELP" && parts[1] != "TYPE")) continue;  // comment
      PrometheusFamily& family = families[parts[2]];
      family.name = parts[2];
      const std::string rest = parts.size() > 3 ? parts[3] : "";
      if (parts[1] == "HELP") {
        family.help = rest.empty() ? " " : rest;  // " ": present but empty
      } else {
        family.type = rest;
      }
      current = parts[2];
      continue;
    }
    absl::StatusOr<PrometheusSample> sample = ParseSample(line);
    if (!sample.ok()) {
      return absl::InvalidArgumentError(
          absl::StrCat("line ", line_number, " '", line, "': ", sample.status().message()));
    }
    std::string family_name = current;
    if (current.empty() || !BelongsTo(sample->name, current, families[current].type)) {
      family_name = sample->name;  // a sample outside its family's block
    }
    PrometheusFamily& family = families[family_name];
    family.name = family_name;
    family.samples.push_back(*std::move(sample));
  }
  return families;
}

std::vector<std::string> LintPrometheusText(const std::string& text,
                                            const PrometheusLintOptions& options) {
  std::vector<std::string> problems;
  absl::StatusOr<std::map<std::string, PrometheusFamily>> families = ParsePrometheusText(text);
  if (!families.ok()) return {std::string(families.status().message())};
  std::set<std::string> series_seen;
  for (const auto& [name, family] : *families) {
    const std::string where = absl::StrCat("family ", name);
    if (!IsMetricName(name)) problems.push_back(where + ": invalid name");
    if (family.help.empty() || family.help == " ") problems.push_back(where + ": no # HELP text");
    if (family.type.empty()) {
      problems.push_back(where + ": no # TYPE line (or a sample outside its family's block)");
      continue;
    }
    static const std::set<std::string> kTypes = {"counter", "gauge", "histogram", "summary",
                                                 "untyped"};
    if (kTypes.count(family.type) == 0) problems.push_back(where + ": unknown type " + family.type);
    for (const PrometheusSample& sample : family.samples) {
      if (!BelongsTo(sample.name, name, family.type)) {
        problems.push_back(where + ": sample " + sample.name + " does not belong to it");
      }
      if (!series_seen.insert(SeriesKey(sample, false)).second) {
        problems.push_back(where + ": series " + SeriesKey(sample, false) + " appears twice");
      }
      for (const auto& [label, value] : sample.labels) {
        if (!IsLabelName(label) || absl::StartsWith(label, "__")) {
          problems.push_back(where + ": invalid label name " + label);
        }
      }
    }
    if (family.type == "histogram") LintHistogram(family, &problems);
    if (family.type == "counter") {
      for (const PrometheusSample& sample : family.samples) {
        if (sample.value < 0) problems.push_back(where + ": a negative counter");
      }
    }

    if (StartsWithAny(name, options.exempt_prefixes)) continue;
    if (!StartsWithAny(name, options.required_prefixes)) {
      problems.push_back(where + ": does not start with " +
                         absl::StrJoin(options.required_prefixes, " or "));
    }
    const bool total = absl::EndsWith(name, "_total");
    if (family.type == "counter" && !total) problems.push_back(where + ": a counter not _total");
    if (family.type != "counter" && total) {
      problems.push_back(where + ": only counters end in _total");
    }
    if (family.type == "histogram") {
      bool unit = false;
      for (const std::string& suffix : options.histogram_units)
        unit |= absl::EndsWith(name, suffix);
      if (!unit) {
        problems.push_back(where + ": a histogram not in base units (" +
                           absl::StrJoin(options.histogram_units, ", ") + ")");
      }
    }
    for (const PrometheusSample& sample : family.samples) {
      for (const auto& [label, value] : sample.labels) {
        if (label == "le" && family.type == "histogram") continue;
        auto allowed = options.allowed_labels.find(label);
        if (allowed == options.allowed_labels.end()) {
          problems.push_back(where + ": label " + label + " is not a known bounded label");
        } else if (!allowed->second.empty() && allowed->second.count(value) == 0) {
          problems.push_back(where + ": label " + label + " has unexpected value '" + value +
                             "' (its values must be a fixed set)");
        }
      }
    }
  }
  return problems;
}

absl::StatusOr<std::string> HttpGet(int port, const std::string& path, std::string* content_type) {
  const int fd = socket(AF_INET, SOCK_STREAM, 0);
  if (fd < 0) return absl::UnavailableError("socket() failed");
  timeval timeout{10, 0};
  setsockopt(fd, SOL_SOCKET, SO_RCVTIMEO, &timeout, sizeof(timeout));
  setsockopt(fd, SOL_SOCKET, SO_SNDTIMEO, &timeout, sizeof(timeout));
  sockaddr_in address{};
  address.sin_family = AF_INET;
  address.sin_port = htons(static_cast<uint16_t>(port));
  address.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  if (connect(fd, reinterpret_cast<sockaddr*>(&address), sizeof(address)) != 0) {
    close(fd);
    return absl::UnavailableError(absl::StrCat("cannot connect to 127.0.0.1:", port));
  }
  // HTTP/1.0: the server closes the connection after the body, no chunking.
  const std::string request =
      absl::StrCat("GET ", path, " HTTP/1.0\r\nHost: 127.0.0.1\r\nAccept: text/plain\r\n\r\n");
  if (send(fd, request.data(), request.size(), 0) != static_cast<ssize_t>(request.size())) {
    close(fd);
    return absl::UnavailableError("cannot send the request");
  }
  std::string response;
  char buffer[8192];
  ssize_t n;
  while ((n = recv(fd, buffer, sizeof(buffer), 0)) > 0) response.append(buffer, n);
  close(fd);
  const size_t header_end = response.find("\r\n\r\n");
  if (header_end == std::string::npos) return absl::UnavailableError("no HTTP header received");
  const std::string head = response.substr(0, header_end);
  if (!absl::StartsWith(head, "HTTP/1.") || head.find(" 200 ") == std::string::npos) {
    return absl::FailedPreconditionError("HTTP status: " + head.substr(0, head.find('\r')));
  }
  if (content_type != nullptr) {
    for (absl::string_view line : absl::StrSplit(head, "\r\n")) {
      if (absl::StartsWithIgnoreCase(line, "content-type:")) {
        *content_type = std::string(absl::StripAsciiWhitespace(line.substr(13)));
      }
    }
  }
  if (absl::StrContains(absl::AsciiStrToLower(head), "transfer-encoding: chunked")) {
    return absl::UnimplementedError("chunked responses are not decoded");
  }
  return response.substr(header_end + 4);
}

}  // namespace topos::testing
