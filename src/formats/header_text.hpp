// What the generated C headers share (the balancing gains of `boram gains`,
// the servo controller of `boram servo`): float literals that survive the
// round trip, the inputs' hash, and the staleness check of `--check`.
#pragma once

#include <string>
#include <string_view>

namespace boram {

// A C float literal that survives the round trip to float: "9.0f", "-8.31543204f".
std::string float_literal(double value);

// FNV-1a, 64 bits, of `text`, as 16 hex digits.
std::string fnv1a_hex(std::string_view text);

// Why `existing` is not the header `expected` ("" when it is, the
// "// Parameter files: ..." line aside: the files' names are a note for the
// reader, what the header depends on is their contents). `hash_macro` names
// the #define holding the inputs' hash, `what` the kind of header.
std::string header_staleness(const std::string& existing, const std::string& expected,
                             std::string_view hash_macro, std::string_view what);

}  // namespace boram
