#pragma once
// Consistent Overhead Byte Stuffing (Cheshire & Baker, 1999): re-codes a packet so that it
// contains no 0x00, which then delimits frames on a byte stream. Overhead is at most one byte
// per 254 bytes plus one. Pure functions, rt-safe (no allocation, no I/O).

#include <cstddef>
#include <cstdint>
#include <span>

namespace drivesim::protocol {

// Largest encoded size of an n-byte packet (without the 0x00 delimiter).
constexpr std::size_t cobs_max_encoded_size(std::size_t n) noexcept { return n + n / 254 + 1; }

// Encodes `in` into `out` (no delimiter appended). Returns the encoded length, or 0 when `out`
// is too small (an empty `in` encodes to the single byte 0x01).
std::size_t cobs_encode(std::span<const std::uint8_t> in, std::span<std::uint8_t> out) noexcept;

// Decodes one frame's bytes (without the delimiter) into `out`. Returns the decoded length, or
// -1 when `in` is not valid COBS (a 0x00 inside, a code byte pointing past the end) or `out` is
// too small.
std::ptrdiff_t cobs_decode(std::span<const std::uint8_t> in, std::span<std::uint8_t> out) noexcept;

}  // namespace drivesim::protocol
