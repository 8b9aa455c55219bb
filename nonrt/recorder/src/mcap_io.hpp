#pragma once
// Little-endian serialisation of the MCAP primitive types (spec, "Serialization"), and a bounds-
// checked cursor for reading them back. Internal to drivesim_mcap.

#include <cstdint>
#include <cstring>
#include <map>
#include <string>
#include <string_view>

#include "drivesim/recorder/mcap.hpp"

namespace drivesim::recorder::mcap::detail {

inline void put_u8(std::string& b, std::uint8_t v) { b.push_back(static_cast<char>(v)); }
inline void put_u16(std::string& b, std::uint16_t v) {
  for (int i = 0; i < 2; ++i) b.push_back(static_cast<char>((v >> (8 * i)) & 0xff));
}
inline void put_u32(std::string& b, std::uint32_t v) {
  for (int i = 0; i < 4; ++i) b.push_back(static_cast<char>((v >> (8 * i)) & 0xff));
}
inline void put_u64(std::string& b, std::uint64_t v) {
  for (int i = 0; i < 8; ++i) b.push_back(static_cast<char>((v >> (8 * i)) & 0xff));
}
inline void put_str(std::string& b, std::string_view s) {
  put_u32(b, static_cast<std::uint32_t>(s.size()));
  b.append(s);
}
inline void put_string_map(std::string& b, const StringMap& m) {
  std::string body;
  for (const auto& [k, v] : m) {
    put_str(body, k);
    put_str(body, v);
  }
  put_u32(b, static_cast<std::uint32_t>(body.size()));
  b += body;
}
inline void put_u16_u64_map(std::string& b, const std::map<std::uint16_t, std::uint64_t>& m) {
  put_u32(b, static_cast<std::uint32_t>(m.size() * 10));
  for (const auto& [k, v] : m) {
    put_u16(b, k);
    put_u64(b, v);
  }
}

// Reads primitives from [p, end); every read checks the bounds and throws Error naming the
// field, so a truncated or corrupt record can never be read past.
class Cursor {
 public:
  Cursor(const unsigned char* p, std::size_t n) : p_(p), end_(p + n), begin_(p) {}
  std::size_t remaining() const { return static_cast<std::size_t>(end_ - p_); }
  std::size_t consumed() const { return static_cast<std::size_t>(p_ - begin_); }
  bool empty() const { return p_ == end_; }

  std::uint8_t u8(const char* what) {
    need(1, what);
    return *p_++;
  }
  std::uint16_t u16(const char* what) { return static_cast<std::uint16_t>(le(2, what)); }
  std::uint32_t u32(const char* what) { return static_cast<std::uint32_t>(le(4, what)); }
  std::uint64_t u64(const char* what) { return le(8, what); }
  std::string_view bytes(std::size_t n, const char* what) {
    need(n, what);
    std::string_view v(reinterpret_cast<const char*>(p_), n);
    p_ += n;
    return v;
  }
  std::string str(const char* what) {
    const std::uint32_t n = u32(what);
    return std::string(bytes(n, what));
  }
  StringMap string_map(const char* what) {
    const std::uint32_t n = u32(what);
    need(n, what);
    Cursor m(p_, n);
    p_ += n;
    StringMap out;
    while (!m.empty()) {
      std::string k = m.str(what);
      out[k] = m.str(what);
    }
    return out;
  }
  std::map<std::uint16_t, std::uint64_t> u16_u64_map(const char* what) {
    const std::uint32_t n = u32(what);
    need(n, what);
    if (n % 10 != 0)
      throw Error(std::string(what) + ": map length " + std::to_string(n) +
                  " is not a multiple of 10 bytes");
    std::map<std::uint16_t, std::uint64_t> out;
    for (std::uint32_t i = 0; i < n / 10; ++i) {
      const std::uint16_t k = u16(what);
      out[k] = u64(what);
    }
    return out;
  }

 private:
  void need(std::size_t n, const char* what) const {
    if (n > remaining()) {
      throw Error(std::string(what) + ": needs " + std::to_string(n) + " bytes, " +
                  std::to_string(remaining()) + " left in the record");
    }
  }
  std::uint64_t le(int n, const char* what) {
    need(static_cast<std::size_t>(n), what);
    std::uint64_t v = 0;
    for (int i = 0; i < n; ++i) v |= static_cast<std::uint64_t>(p_[i]) << (8 * i);
    p_ += n;
    return v;
  }
  const unsigned char* p_;
  const unsigned char* end_;
  const unsigned char* begin_;
};

}  // namespace drivesim::recorder::mcap::detail
