#include "drivesim/protocol/cab.hpp"

#include <cmath>
#include <cstring>

#include "drivesim/protocol/cobs.hpp"
#include "drivesim/protocol/crc.hpp"
#include "drivesim/protocol/scaled.hpp"

namespace drivesim::protocol {

namespace {

template <class T>
bool decode_body(std::span<const std::uint8_t> body, CabMessage& out) noexcept {
  T m;
  std::memcpy(&m, body.data(), sizeof(T));
  if (!cab_valid(m)) return false;
  out = m;
  return true;
}

bool flag(std::uint8_t v) noexcept { return v <= 1; }

}  // namespace

std::size_t cab_body_size(std::uint8_t type) noexcept {
  switch (static_cast<CabMessageType>(type)) {
    case CabMessageType::kInputs:
      return sizeof(CabInputs);
    case CabMessageType::kStatus:
      return sizeof(CabStatus);
    case CabMessageType::kTorque:
      return sizeof(TorqueCommand);
    case CabMessageType::kPedalFeel:
      return sizeof(PedalFeel);
    case CabMessageType::kInstruments:
      return sizeof(Instruments);
    case CabMessageType::kControl:
      return sizeof(HostControl);
  }
  return 0;
}

bool cab_valid(const CabInputs& m) noexcept {
  return m.gear <= kCabGearMax && flag(m.estop) && m.reserved == 0;
}
bool cab_valid(const CabStatus& m) noexcept { return m.reserved == 0; }
bool cab_valid(const TorqueCommand& m) noexcept {
  // −32768 has no positive twin: the torque range is symmetric.
  return m.torque_nm_x1000 != INT16_MIN && flag(m.enable) && m.reserved == 0 && m.reserved2 == 0;
}
bool cab_valid(const PedalFeel&) noexcept { return true; }  // every value is a valid force law
bool cab_valid(const Instruments& m) noexcept {
  return m.selector <= kCabGearMax && m.gear >= -1 && m.gear <= 9;
}
bool cab_valid(const HostControl& m) noexcept {
  return m.command <= kCabCommandMax && m.reserved0 == 0 && m.reserved1 == 0;
}
bool cab_valid(const CabMessage& m) noexcept {
  return std::visit([](const auto& x) { return cab_valid(x); }, m);
}

std::size_t encode_cab_frame(const CabMessage& m, std::uint16_t seq,
                             std::span<std::uint8_t> out) noexcept {
  if (!cab_valid(m)) return 0;
  std::uint8_t packet[kCabMaxPacketBytes];
  std::size_t n = 0;
  std::visit(
      [&](const auto& x) {
        using T = std::decay_t<decltype(x)>;
        packet[0] = kCabProtocolVersion;
        packet[1] = static_cast<std::uint8_t>(T::kType);
        std::memcpy(packet + 2, &seq, 2);
        std::memcpy(packet + kCabHeaderBytes, &x, sizeof(T));
        n = kCabHeaderBytes + sizeof(T);
      },
      m);
  const std::uint16_t crc = crc16_ccitt_false({packet, n});
  std::memcpy(packet + n, &crc, 2);
  n += kCabCrcBytes;
  if (out.size() < cobs_max_encoded_size(n) + 2) return 0;
  // Delimiters on both sides: whatever garbage came before, this frame starts clean.
  out[0] = 0x00;
  const std::size_t e = cobs_encode({packet, n}, out.subspan(1));
  if (e == 0) return 0;
  out[e + 1] = 0x00;
  return e + 2;
}

const char* to_string(CabDecodeError e) noexcept {
  switch (e) {
    case CabDecodeError::kNone:
      return "ok";
    case CabDecodeError::kFraming:
      return "framing error (bad COBS, empty, too short or too long)";
    case CabDecodeError::kCrc:
      return "CRC mismatch";
    case CabDecodeError::kVersion:
      return "protocol version mismatch";
    case CabDecodeError::kUnknownType:
      return "unknown message type";
    case CabDecodeError::kLength:
      return "body length does not match the message type";
    case CabDecodeError::kRange:
      return "field out of range";
  }
  return "?";
}

CabDecodeError decode_cab_frame(std::span<const std::uint8_t> cobs_bytes, CabFrame& out) noexcept {
  std::uint8_t packet[kCabMaxPacketBytes + 8];
  if (cobs_bytes.empty()) return CabDecodeError::kFraming;
  const std::ptrdiff_t n = cobs_decode(cobs_bytes, packet);
  if (n < static_cast<std::ptrdiff_t>(kCabHeaderBytes + kCabCrcBytes))
    return CabDecodeError::kFraming;
  const auto len = static_cast<std::size_t>(n);
  std::uint16_t crc_rx;
  std::memcpy(&crc_rx, packet + len - kCabCrcBytes, 2);
  if (crc16_ccitt_false({packet, len - kCabCrcBytes}) != crc_rx) return CabDecodeError::kCrc;
  if (packet[0] != kCabProtocolVersion) return CabDecodeError::kVersion;
  const std::size_t body_size = cab_body_size(packet[1]);
  if (body_size == 0) return CabDecodeError::kUnknownType;
  if (len != kCabHeaderBytes + body_size + kCabCrcBytes) return CabDecodeError::kLength;
  const std::span<const std::uint8_t> body{packet + kCabHeaderBytes, body_size};
  bool ok = false;
  switch (static_cast<CabMessageType>(packet[1])) {
    case CabMessageType::kInputs:
      ok = decode_body<CabInputs>(body, out.message);
      break;
    case CabMessageType::kStatus:
      ok = decode_body<CabStatus>(body, out.message);
      break;
    case CabMessageType::kTorque:
      ok = decode_body<TorqueCommand>(body, out.message);
      break;
    case CabMessageType::kPedalFeel:
      ok = decode_body<PedalFeel>(body, out.message);
      break;
    case CabMessageType::kInstruments:
      ok = decode_body<Instruments>(body, out.message);
      break;
    case CabMessageType::kControl:
      ok = decode_body<HostControl>(body, out.message);
      break;
  }
  if (!ok) return CabDecodeError::kRange;
  std::memcpy(&out.seq, packet + 2, 2);
  return CabDecodeError::kNone;
}

void CabStreamDecoder::error(CabDecodeError e) noexcept {
  last_error_ = e;
  switch (e) {
    case CabDecodeError::kNone:
      break;
    case CabDecodeError::kFraming:
      ++counters_.framing_errors;
      break;
    case CabDecodeError::kCrc:
      ++counters_.crc_errors;
      break;
    case CabDecodeError::kVersion:
      ++counters_.version_mismatches;
      break;
    case CabDecodeError::kUnknownType:
      ++counters_.unknown_types;
      break;
    case CabDecodeError::kLength:
      ++counters_.length_errors;
      break;
    case CabDecodeError::kRange:
      ++counters_.range_errors;
      break;
  }
}

bool CabStreamDecoder::push(std::uint8_t byte) noexcept {
  ++counters_.bytes;
  if (byte != 0x00) {
    if (len_ < kBufferBytes)
      buf_[len_++] = byte;
    else
      overflow_ = true;
    return false;
  }
  // A delimiter: decode what came before it. Back-to-back delimiters (idle fill, or the first
  // byte after a resync) are not errors.
  const std::size_t len = len_;
  const bool overflow = overflow_;
  len_ = 0;
  overflow_ = false;
  if (overflow) {
    error(CabDecodeError::kFraming);
    return false;
  }
  if (len == 0) return false;
  CabFrame f;
  const CabDecodeError e = decode_cab_frame({buf_, len}, f);
  if (e != CabDecodeError::kNone) {
    error(e);
    return false;
  }
  if (have_seq_) {
    const auto delta = static_cast<std::uint16_t>(f.seq - last_seq_);
    if (delta == 0) {
      ++counters_.duplicates;
      return false;
    }
    if (delta != 1) {
      ++counters_.sequence_gaps;
      counters_.frames_lost += static_cast<std::uint16_t>(delta - 1u);
    }
  }
  have_seq_ = true;
  last_seq_ = f.seq;
  frame_ = f;
  ++counters_.frames;
  return true;
}

void CabStreamDecoder::reset_stream() noexcept {
  len_ = 0;
  overflow_ = false;
  have_seq_ = false;
}

bool instruments_from_si(double speed_mps, double engine_speed_radps, std::uint8_t selector,
                         std::int8_t gear, std::uint16_t lamps, Instruments& out) noexcept {
  Instruments m{};
  if (!to_scaled<std::uint16_t>(std::fabs(speed_mps), kSpeedScale, m.speed_mps_x100) ||
      !to_scaled<std::uint16_t>(engine_speed_radps, kEngineSpeedScale, m.engine_speed_radps_x10))
    return false;
  m.selector = selector;
  m.gear = gear;
  m.lamps = lamps;
  if (!cab_valid(m)) return false;
  out = m;
  return true;
}

bool pedal_feel_from_si(double preload_n, double stiffness_n_per_m, double damping_ns_per_m,
                        double friction_n, PedalFeelParams& out) noexcept {
  PedalFeelParams p{};
  if (!to_scaled<std::uint16_t>(preload_n, 10.0, p.preload_n_x10) ||
      !to_scaled<std::uint16_t>(stiffness_n_per_m, 1.0, p.stiffness_n_per_m) ||
      !to_scaled<std::uint16_t>(damping_ns_per_m, 10.0, p.damping_ns_per_m_x10) ||
      !to_scaled<std::uint16_t>(friction_n, 10.0, p.friction_n_x10))
    return false;
  out = p;
  return true;
}

bool torque_to_wire(double torque_nm, std::int16_t& out) noexcept {
  return to_scaled<std::int16_t>(torque_nm, kTorqueScale, out, -INT16_MAX, INT16_MAX);
}

}  // namespace drivesim::protocol
