#include "drivesim/protocol/cobs.hpp"

namespace drivesim::protocol {

std::size_t cobs_encode(std::span<const std::uint8_t> in, std::span<std::uint8_t> out) noexcept {
  if (out.size() < cobs_max_encoded_size(in.size())) return 0;
  std::size_t code_at = 0;  // where the current block's code byte goes
  std::size_t w = 1;
  std::uint8_t code = 1;
  for (std::size_t i = 0; i < in.size(); ++i) {
    const std::uint8_t b = in[i];
    if (b == 0) {
      out[code_at] = code;
      code_at = w++;
      code = 1;
      continue;
    }
    out[w++] = b;
    // A full block (254 data bytes) closes without an implied zero; the last one needs no
    // successor (the common form: 254 non-zero bytes encode to 0xFF and the bytes).
    if (++code == 0xFF && i + 1 < in.size()) {
      out[code_at] = code;
      code_at = w++;
      code = 1;
    }
  }
  out[code_at] = code;
  return w;
}

std::ptrdiff_t cobs_decode(std::span<const std::uint8_t> in, std::span<std::uint8_t> out) noexcept {
  std::size_t r = 0;
  std::size_t w = 0;
  while (r < in.size()) {
    const std::uint8_t code = in[r++];
    if (code == 0) return -1;
    const std::size_t run = code - 1u;
    if (r + run > in.size()) return -1;
    if (w + run > out.size()) return -1;
    for (std::size_t i = 0; i < run; ++i) {
      if (in[r] == 0) return -1;
      out[w++] = in[r++];
    }
    // A block shorter than 254 data bytes ends in an implied zero, except at the very end.
    if (code != 0xFF && r < in.size()) {
      if (w >= out.size()) return -1;
      out[w++] = 0;
    }
  }
  return static_cast<std::ptrdiff_t>(w);
}

}  // namespace drivesim::protocol
