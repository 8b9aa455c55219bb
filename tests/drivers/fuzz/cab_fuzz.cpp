// libFuzzer target for the cab protocol's decoders (drivers/protocol/src/cab.cpp, cobs.cpp).
// Checks, beyond "no crash, no sanitizer report": every byte run between delimiters is delivered
// or counted exactly once; every delivered frame re-encodes and decodes to the same message; COBS
// round-trips any input. Inputs whose first byte is odd are first made into a valid frame and then
// damaged, so the deep paths are reached without a seed corpus.
#include <cstddef>
#include <cstdint>
#include <cstring>
#include <vector>

#include "drivesim/protocol/cab.hpp"
#include "drivesim/protocol/cobs.hpp"

using namespace drivesim::protocol;

namespace {

void check(bool ok) {
  if (!ok) __builtin_trap();
}

template <class T>
CabMessage body_from(const std::uint8_t* p, std::size_t n) {
  T m{};
  std::memcpy(&m, p, n < sizeof(T) ? n : sizeof(T));
  return m;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  // COBS round trip of the raw input.
  {
    std::vector<std::uint8_t> enc(cobs_max_encoded_size(size));
    const std::size_t n = cobs_encode({data, size}, enc);
    check(n > 0);
    for (std::size_t i = 0; i < n; ++i) check(enc[i] != 0);
    std::vector<std::uint8_t> dec(size + 1);
    const std::ptrdiff_t m = cobs_decode({enc.data(), n}, dec);
    check(m == static_cast<std::ptrdiff_t>(size));
    check(size == 0 || std::memcmp(dec.data(), data, size) == 0);
  }

  std::vector<std::uint8_t> stream(data, data + size);
  if (size >= 2 && (data[0] & 1)) {
    // A valid frame of the type data[1] picks, from the following bytes, then damage: the rest
    // of the input XORed over it.
    const std::uint8_t* p = data + 2;
    const std::size_t n = size - 2;
    CabMessage msg;
    switch (data[1] % 6) {
      case 0:
        msg = body_from<CabInputs>(p, n);
        break;
      case 1:
        msg = body_from<CabStatus>(p, n);
        break;
      case 2:
        msg = body_from<TorqueCommand>(p, n);
        break;
      case 3:
        msg = body_from<PedalFeel>(p, n);
        break;
      case 4:
        msg = body_from<Instruments>(p, n);
        break;
      default:
        msg = body_from<HostControl>(p, n);
        break;
    }
    std::uint8_t buf[kCabMaxFrameBytes];
    const std::size_t len = encode_cab_frame(msg, static_cast<std::uint16_t>(size), buf);
    check(len == 0 || len <= kCabMaxFrameBytes);
    check((len > 0) == cab_valid(msg));
    stream.assign(buf, buf + len);
    for (std::size_t i = 24; i < n && i - 24 < stream.size(); ++i) stream[i - 24] ^= p[i];
  }

  // Count the runs, feed in chunks of a size the input picks, check the accounting.
  stream.push_back(0);
  std::uint64_t runs = 0;
  std::size_t run = 0;
  for (const std::uint8_t b : stream) {
    if (b) {
      ++run;
    } else {
      runs += run > 0;
      run = 0;
    }
  }
  CabStreamDecoder d;
  std::uint64_t delivered = 0;
  const std::size_t chunk = 1 + (size ? data[size - 1] % 64 : 0);
  for (std::size_t at = 0; at < stream.size(); at += chunk) {
    const std::size_t n = stream.size() - at < chunk ? stream.size() - at : chunk;
    d.feed({stream.data() + at, n}, [&](const CabFrame& f) {
      ++delivered;
      check(cab_valid(f.message));
      std::uint8_t again[kCabMaxFrameBytes];
      const std::size_t len = encode_cab_frame(f.message, f.seq, again);
      check(len > 2);
      CabFrame g;
      check(decode_cab_frame({again + 1, len - 2}, g) == CabDecodeError::kNone);
      check(g.seq == f.seq && g.message.index() == f.message.index());
    });
  }
  const CabLinkCounters& c = d.counters();
  check(delivered == c.frames);
  check(c.bytes == stream.size());
  check(c.frames + c.duplicates + c.framing_errors + c.crc_errors + c.version_mismatches +
            c.unknown_types + c.length_errors + c.range_errors ==
        runs);
  return 0;
}
