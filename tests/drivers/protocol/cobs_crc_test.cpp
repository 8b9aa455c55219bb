// COBS framing and CRC-16/CCITT-FALSE (drivers/protocol/src/cobs.cpp, crc.cpp).
#include <gtest/gtest.h>

#include <cstdint>
#include <random>
#include <vector>

#include "drivesim/protocol/cobs.hpp"
#include "drivesim/protocol/crc.hpp"

namespace drivesim::protocol {
namespace {

using Bytes = std::vector<std::uint8_t>;

Bytes encode(const Bytes& in) {
  Bytes out(cobs_max_encoded_size(in.size()));
  const std::size_t n = cobs_encode(in, out);
  EXPECT_GT(n, 0u);
  out.resize(n);
  return out;
}

TEST(Crc16, CheckValueOfTheCatalogue) {
  const std::uint8_t s[] = {'1', '2', '3', '4', '5', '6', '7', '8', '9'};
  EXPECT_EQ(crc16_ccitt_false(s), 0x29B1);
  EXPECT_EQ(crc16_ccitt_false({}), 0xFFFF);
}

TEST(Crc16, ContinuesAcrossChunks) {
  const std::uint8_t s[] = {'1', '2', '3', '4', '5', '6', '7', '8', '9'};
  const std::uint16_t part = crc16_ccitt_false({s, 4});
  EXPECT_EQ(crc16_ccitt_false({s + 4, 5}, part), 0x29B1);
}

TEST(Cobs, KnownVectors) {
  EXPECT_EQ(encode({}), (Bytes{0x01}));
  EXPECT_EQ(encode({0x00}), (Bytes{0x01, 0x01}));
  EXPECT_EQ(encode({0x00, 0x00}), (Bytes{0x01, 0x01, 0x01}));
  EXPECT_EQ(encode({0x11, 0x22, 0x00, 0x33}), (Bytes{0x03, 0x11, 0x22, 0x02, 0x33}));
  EXPECT_EQ(encode({0x11, 0x00, 0x00, 0x00}), (Bytes{0x02, 0x11, 0x01, 0x01, 0x01}));
  // 254 non-zero bytes: one full block, no trailing empty block.
  Bytes in(254);
  for (std::size_t i = 0; i < in.size(); ++i) in[i] = static_cast<std::uint8_t>(i + 1);
  Bytes want{0xFF};
  want.insert(want.end(), in.begin(), in.end());
  EXPECT_EQ(encode(in), want);
  // 255 bytes 01 … FF: a full block then a block of one.
  in.push_back(0xFF);
  want.push_back(0x02);
  want.push_back(0xFF);
  EXPECT_EQ(encode(in), want);
}

TEST(Cobs, RoundTripsAnyPacketAndNeverEmitsZero) {
  std::mt19937 rng(7);
  for (std::size_t len = 0; len < 700; len += 1 + len / 16) {
    for (int density : {0, 1, 50, 255}) {  // how often a byte is zero, out of 256
      Bytes in(len);
      for (auto& b : in)
        b = static_cast<int>(rng() % 256) < density ? 0
                                                    : static_cast<std::uint8_t>(1 + rng() % 255);
      const Bytes enc = encode(in);
      ASSERT_LE(enc.size(), cobs_max_encoded_size(len));
      for (auto b : enc) ASSERT_NE(b, 0);
      Bytes dec(len + 1);
      const std::ptrdiff_t n = cobs_decode(enc, dec);
      ASSERT_EQ(n, static_cast<std::ptrdiff_t>(len)) << "len " << len << " density " << density;
      dec.resize(len);
      ASSERT_EQ(dec, in);
    }
  }
}

TEST(Cobs, RefusesMalformedInput) {
  std::uint8_t out[16];
  const Bytes zero_inside{0x03, 0x11, 0x00};
  EXPECT_EQ(cobs_decode(zero_inside, out), -1);
  const Bytes past_end{0x05, 0x11, 0x22};
  EXPECT_EQ(cobs_decode(past_end, out), -1);
  const Bytes code_zero{0x00};
  EXPECT_EQ(cobs_decode(code_zero, out), -1);
  const Bytes too_big{0x05, 1, 2, 3, 4};
  std::uint8_t small[3];
  EXPECT_EQ(cobs_decode(too_big, small), -1);
}

TEST(Cobs, RefusesTooSmallOutput) {
  const Bytes in{1, 2, 3};
  std::uint8_t out[3];  // needs 4
  EXPECT_EQ(cobs_encode(in, out), 0u);
}

}  // namespace
}  // namespace drivesim::protocol
