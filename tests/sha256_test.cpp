// SHA-256 against the FIPS 180-2 example vectors and against sha256sum.
#include "formats/sha256.hpp"

#include <gtest/gtest.h>

#include "cli_runner.hpp"

namespace boram {
namespace sha256_test {

TEST(Sha256, MatchesTheStandardsExamples) {
  EXPECT_EQ(sha256_hex(""), "e3b0c44298fc1c149afbf4c8996fb92427ae41e4649b934ca495991b7852b855");
  EXPECT_EQ(sha256_hex("abc"), "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad");
  EXPECT_EQ(sha256_hex("abcdbcdecdefdefgefghfghighijhijkijkljklmklmnlmnomnopnopq"),
            "248d6a61d20638b8e5c026930c3e6039a33ce45964ff2167f6ecedd419db06c1");
  EXPECT_EQ(sha256_hex(std::string(1000000, 'a')),
            "cdc76e5c9914fb9281a1c7e284d73e67f1809a48a497200e046d39ccc7112cd0");
}

TEST(Sha256, AgreesWithSha256sumAtEveryPaddingBoundary) {
  testing::TempDir dir;
  for (std::size_t n : {55u, 56u, 63u, 64u, 65u, 119u, 120u, 128u}) {
    std::string text;
    for (std::size_t i = 0; i < n; ++i) text += static_cast<char>('!' + (i * 7) % 90);
    std::string path = dir.file("f" + std::to_string(n));
    testing::write_text(path, text);
    auto r = testing::run_program("/usr/bin/sha256sum", {path});
    ASSERT_EQ(r.exit_code, 0) << r.err;
    EXPECT_EQ(r.out.substr(0, 64), sha256_hex(text)) << n;
  }
}

}  // namespace sha256_test
}  // namespace boram
