// JSON string literals for the bench tools' hand-written JSON (evaluation
// reports, topos-loadgen rows, crash-loop reports): one escaper, so that every
// report quotes a reason, a name or a path the same way.
//
// JsonString("a\"b") is "\"a\\\"b\"" (quotes included). '"' and '\\' are
// escaped with a backslash and every control character below 0x20 (newlines,
// tabs, NUL) as \u00XX, so the literal is valid JSON (RFC 8259 §7) whatever the
// bytes. Other bytes pass through unchanged: UTF-8 text stays UTF-8; bytes that
// are not UTF-8 stay as they are (the reports quote ASCII and UTF-8 only).
//
// A plain function; thread-safe.
#ifndef TOPOS_BENCH_LIB_JSON_STRING_H_
#define TOPOS_BENCH_LIB_JSON_STRING_H_

#include <string>
#include <string_view>

namespace topos::bench {

std::string JsonString(std::string_view text);

}  // namespace topos::bench

#endif  // TOPOS_BENCH_LIB_JSON_STRING_H_
