#pragma once
// CRC-16/CCITT-FALSE (poly 0x1021, init 0xFFFF, no reflection, xorout 0; check("123456789") =
// 0x29B1), the cab link's frame check. Table-driven, rt-safe (no allocation, no I/O).

#include <cstdint>
#include <span>

namespace drivesim::protocol {

inline constexpr std::uint16_t kCrc16Init = 0xFFFF;

// Continue a CRC over `data` from `crc` (start with kCrc16Init).
std::uint16_t crc16_ccitt_false(std::span<const std::uint8_t> data,
                                std::uint16_t crc = kCrc16Init) noexcept;

}  // namespace drivesim::protocol
