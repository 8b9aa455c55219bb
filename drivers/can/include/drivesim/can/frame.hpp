#pragma once
// A classic CAN 2.0A data frame: 11-bit identifier, 0 … 8 data bytes. No remote frames, no
// extended ids, no CAN FD: the servo DAQ protocol (docs/protocols/daq.md) uses none of them.
// Trivially copyable; rt-safe.

#include <array>
#include <cstdint>
#include <type_traits>

namespace drivesim::can {

inline constexpr std::uint16_t kMaxStandardId = 0x7FF;
inline constexpr std::uint8_t kMaxDlc = 8;

struct Frame {
  std::uint16_t id = 0;                // 11-bit identifier (0 … 0x7FF); lower wins arbitration
  std::uint8_t dlc = 0;                // data length (0 … 8) [bytes]
  std::uint8_t reserved = 0;           // zero
  std::array<std::uint8_t, 8> data{};  // payload; bytes at and past dlc are zero
  std::int64_t timestamp_ns = 0;       // receive time, CLOCK_REALTIME from the kernel on
                                       // SocketCAN, CLOCK_MONOTONIC on the simulated bus;
                                       // 0 when unknown or on send [ns]
};
static_assert(std::is_trivially_copyable_v<Frame>);
static_assert(sizeof(Frame) == 24);

// A frame is well formed when its id fits 11 bits and dlc ≤ 8.
constexpr bool valid(const Frame& f) noexcept { return f.id <= kMaxStandardId && f.dlc <= kMaxDlc; }

// Payload equality (id, dlc, the first dlc bytes); the timestamp is not compared.
constexpr bool same_payload(const Frame& a, const Frame& b) noexcept {
  if (a.id != b.id || a.dlc != b.dlc) return false;
  for (std::uint8_t i = 0; i < a.dlc && i < kMaxDlc; ++i)
    if (a.data[i] != b.data[i]) return false;
  return true;
}

}  // namespace drivesim::can
