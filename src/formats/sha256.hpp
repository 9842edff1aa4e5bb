// SHA-256 (FIPS 180-4) of a file's bytes, so that a report records exactly
// which inputs produced it.
#pragma once

#include <string>
#include <string_view>

namespace boram {

// The digest of `bytes` as 64 lower-case hexadecimal digits.
std::string sha256_hex(std::string_view bytes);

}  // namespace boram
