// The telemetry CSV's text: format_g9 against std::to_chars(general, 9) (printf's %.9g) over the
// whole double range and its edge cases, and whole TelemetryCsv rows (its per-column text cache
// and block writes included) against a row formatted value by value with to_chars.

#include <gtest/gtest.h>
#include <unistd.h>

#include <array>
#include <bit>
#include <charconv>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <limits>
#include <random>
#include <sstream>
#include <string>
#include <string_view>
#include <system_error>
#include <vector>

#include "drivesim/nonrt/core_attach.hpp"

namespace {

namespace fs = std::filesystem;
using drivesim::nonrt::format_g9;
using drivesim::nonrt::kG9MaxChars;

std::string reference(double v) {
  char b[64];
  return std::string(b, std::to_chars(b, b + sizeof b, v, std::chars_format::general, 9).ptr);
}

// format_g9's text; `overrun` is set when it touched a byte past first + kG9MaxChars.
std::string fast(double v, bool* overrun = nullptr) {
  char b[64];
  std::memset(b, 0x7f, sizeof b);
  const std::string text(b, format_g9(b, b + sizeof b, v));
  if (overrun) {
    for (std::size_t i = kG9MaxChars; i < sizeof b; ++i) *overrun |= b[i] != 0x7f;
  }
  return text;
}

// Counts mismatches and reports the first few with the value's bits.
struct Checker {
  std::uint64_t checked = 0, bad = 0;
  void operator()(double v) {
    ++checked;
    bool overrun = false;
    const std::string want = reference(v), got = fast(v, &overrun);
    if (overrun && ++bad <= 10) ADD_FAILURE() << "wrote past kG9MaxChars for " << want;
    if (got != want && ++bad <= 10) {
      ADD_FAILURE() << "bits 0x" << std::hex << std::bit_cast<std::uint64_t>(v) << std::dec
                    << ": format_g9 '" << got << "', to_chars '" << want << "'";
    }
  }
  // v and its nearest neighbours on both sides.
  void around(double v) {
    (*this)(v);
    (*this)(std::nextafter(v, std::numeric_limits<double>::infinity()));
    (*this)(std::nextafter(v, -std::numeric_limits<double>::infinity()));
    (*this)(-v);
  }
};

TEST(FormatG9, EdgeCasesMatchToChars) {
  Checker check;
  constexpr double kInf = std::numeric_limits<double>::infinity();
  const double nan = std::numeric_limits<double>::quiet_NaN();
  for (double v : {0.0,
                   -0.0,
                   kInf,
                   -kInf,
                   nan,
                   -nan,
                   std::numeric_limits<double>::signaling_NaN(),
                   std::numeric_limits<double>::denorm_min(),
                   std::numeric_limits<double>::min(),
                   std::numeric_limits<double>::max(),
                   std::numeric_limits<double>::epsilon(),
                   1.0,
                   0.5,
                   0.1,
                   1e-4,
                   1e-5,
                   9.99999999e-5,
                   9.999999995e-5,
                   123456789.0,
                   999999999.0,
                   999999999.5,
                   999999999.4,
                   1e9,
                   1234567890.0,
                   1e15,
                   1e16,
                   1e17,
                   1e21,
                   1e22,
                   9007199254740992.0,
                   9007199254740993.0,
                   4503599627370496.5}) {
    check.around(v);
  }
  // Every power of ten and of two the type holds, with their neighbours.
  for (int k = -324; k <= 308; ++k) {
    check.around(std::strtod(("1e" + std::to_string(k)).c_str(), nullptr));
  }
  // Subnormals: the smallest ones, one per binade, and random ones.
  for (std::uint64_t bits = 1; bits < 5000; ++bits) check(std::bit_cast<double>(bits));
  for (int k = 0; k < 52; ++k) check.around(std::bit_cast<double>(std::uint64_t{1} << k));
  for (int k = -1074; k <= 1023; ++k) check.around(std::ldexp(1.0, k));
  // Integers around the widths %g switches at, and every small integer.
  for (int i = -100000; i <= 100000; ++i) check(static_cast<double>(i));
  for (double base : {1e8, 1e9, 1e10}) {
    for (int i = -1000; i <= 1000; ++i) check.around(base + i);
  }
  // The text is the same as printf's, too.
  char b[64];
  for (double v : {-0.0, 1e-5, 0.0001, 1e9, 123456789.0, -4.94065646e-324, 2.5e-7}) {
    std::snprintf(b, sizeof b, "%.9g", v);
    EXPECT_EQ(fast(v), b);
  }
  EXPECT_EQ(fast(-0.0), "-0");
  EXPECT_EQ(fast(1e-5), "1e-05");
  EXPECT_EQ(fast(-kInf), "-inf");
  EXPECT_EQ(check.bad, 0u);
}

// Exact midpoints between two 9-digit numbers (the one case the shortest digits cannot decide:
// printf rounds half to even) and the doubles nearest to inexact ones, with their neighbours.
TEST(FormatG9, RoundingMidpointsMatchToChars) {
  Checker check;
  std::mt19937_64 rng(7);
  std::uniform_int_distribution<std::uint64_t> nine(100000000, 999999999);
  for (int i = 0; i < 200000; ++i) {
    const std::uint64_t m = nine(rng) * 10 + 5;  // 10 digits, a 5 last
    const int q = static_cast<int>(rng() % 60) - 40;
    // Exactly representable when q >= -k and m·10^q fits the mantissa: 1234567895e-1 and so on.
    if (q < 0) {
      check.around(static_cast<double>(m) / std::pow(10.0, -q));
    } else {
      check.around(static_cast<double>(m) * std::pow(10.0, q));
    }
    check.around(std::stod(std::to_string(m) + "e" + std::to_string(q)));  // correctly rounded
  }
  // Ties that are exact doubles: a 10-digit odd multiple of 5 over a power of two.
  for (int i = 0; i < 200000; ++i) {
    const std::uint64_t m = nine(rng) * 10 + 5;
    check.around(std::ldexp(static_cast<double>(m), -static_cast<int>(rng() % 12)));
    check.around(static_cast<double>(m) * std::pow(10.0, static_cast<double>(rng() % 8)));
  }
  EXPECT_EQ(check.bad, 0u);
  std::printf("checked %llu values near rounding midpoints\n",
              static_cast<unsigned long long>(check.checked));
}

TEST(FormatG9, RandomDoublesOverTheWholeRangeMatchToChars) {
  Checker check;
  std::mt19937_64 rng(1);
  for (int i = 0; i < 1000000; ++i) check(std::bit_cast<double>(rng()));       // every bit pattern
  for (int i = 0; i < 100000; ++i) check(std::bit_cast<double>(rng() >> 12));  // subnormals
  // Values a simulation writes: any mantissa, magnitudes 1e-12 … 1e12.
  std::uniform_real_distribution<double> mantissa(-1.0, 1.0);
  for (int i = 0; i < 1000000; ++i) {
    check(std::ldexp(mantissa(rng), static_cast<int>(rng() % 80) - 40));
  }
  // Few significant digits (inputs, set points, integers times powers of ten).
  for (int i = 0; i < 300000; ++i) {
    const double digits = static_cast<double>(rng() % 100000000000ULL);
    check(digits * std::pow(10.0, static_cast<double>(static_cast<int>(rng() % 40) - 30)));
  }
  EXPECT_EQ(check.bad, 0u);
}

// The digits without division, for every one of the 9·10^8 nine-digit numbers (an odometer of
// characters is the reference).
TEST(FormatG9, EveryNineDigitNumberGetsItsDigits) {
  char want[9] = {'1', '0', '0', '0', '0', '0', '0', '0', '0'};
  std::uint64_t bad = 0;
  for (std::uint32_t u = 100000000; u < 1000000000; ++u) {
    char got[16];
    drivesim::nonrt::detail::write_nine_digits(got, u);
    if (std::memcmp(got, want, 9) != 0 && ++bad <= 10) {
      ADD_FAILURE() << u << ": '" << std::string_view(got, 9) << "'";
    }
    for (int i = 8; i >= 0 && ++want[i] > '9'; --i) want[i] = '0';  // the next number
  }
  EXPECT_EQ(bad, 0u);
}

// The values format_g9 scales by an exact power of ten (magnitudes ~1e-14 … 1e30): across every
// decade, at its edges (where the first estimate of the decimal exponent is one too small), and
// around the 9-digit midpoints it must leave to to_chars, over many mantissas.
TEST(FormatG9, ScaledValuesMatchToCharsInEveryDecade) {
  Checker check;
  std::mt19937_64 rng(11);
  std::uniform_real_distribution<double> unit(1.0, 10.0);
  std::uniform_int_distribution<std::uint64_t> nine(100000000, 999999999);
  for (int x = -16; x <= 32; ++x) {
    const double decade = std::pow(10.0, x);
    check.around(decade);
    check.around(decade * 9.999999995);  // rounds up to the next decade
    check.around(decade * 9.999999994);
    for (int i = 0; i < 20000; ++i) check(unit(rng) * decade);
    for (int i = 0; i < 2000; ++i) {
      // Near a midpoint d.dddddddd5 (not exact in binary: the nearest double and its neighbours).
      const double m = (static_cast<double>(nine(rng)) + 0.5) * 1e-8;
      check.around(m * decade);
    }
  }
  // Powers of two across the same range: where the binary exponent's estimate of the decimal
  // one is off by one.
  for (int k = -50; k <= 100; ++k) check.around(std::ldexp(1.0, k));
  EXPECT_EQ(check.bad, 0u);
  std::printf("checked %llu values\n", static_cast<unsigned long long>(check.checked));
}

TEST(FormatG9, WithLittleRoomItDefersToToChars) {
  char b[kG9MaxChars];
  for (double v : {1.25, -4.94065646e-324, 1e300}) {
    for (std::ptrdiff_t room = 1; room < kG9MaxChars; ++room) {
      char want[kG9MaxChars];
      const auto r = std::to_chars(want, want + room, v, std::chars_format::general, 9);
      char* const got = format_g9(b, b + room, v);
      ASSERT_EQ(got - b, r.ptr - want) << v << " in " << room;
      if (r.ec != std::errc{}) continue;  // too little room: `last` back, the bytes unspecified
      EXPECT_EQ(std::string_view(b, static_cast<std::size_t>(got - b)),
                std::string_view(want, static_cast<std::size_t>(r.ptr - want)));
    }
  }
}

// Whole rows: fields that change every row, hold their value (the cache's case), switch between
// 0 and -0 (same value, other text), turn non-finite, or take any bit pattern.
TEST(TelemetryCsvText, RowsMatchAValueByValueReference) {
  namespace shm = drivesim::shm;
  const fs::path dir =
      fs::temp_directory_path() / ("drivesim_csv_test_" + std::to_string(getpid()));
  fs::create_directories(dir);
  const fs::path file = dir / "telemetry.csv";
  const std::vector<bool> integer = drivesim::nonrt::telemetry_integer_columns();
  const std::vector<std::string> names = drivesim::nonrt::telemetry_columns();
  ASSERT_EQ(integer.size(), names.size());

  std::string want;
  for (std::size_t i = 0; i < names.size(); ++i) want += (i ? "," : "") + names[i];
  want += '\n';
  std::mt19937_64 rng(3);
  std::uniform_real_distribution<double> uniform(-1.0, 1.0);
  constexpr std::size_t kStateDoubles =
      (offsetof(shm::VehicleState, slip_angle_max_rad) - offsetof(shm::VehicleState, x_m)) /
          sizeof(double) +
      1;
  constexpr std::size_t kMotionDoubles = 6 + 3 + 6 + 6 + 6;  // pose … valve_cmd
  static_assert(offsetof(shm::MotionState, supervisor_state) == kMotionDoubles * sizeof(double));
  std::array<double, kStateDoubles + kMotionDoubles> fields{};
  shm::TelemetrySample s{};
  constexpr int kRows = 20000;  // some 20 block writes of 64 KiB
  std::uint64_t rows_with_gap = 0, lost = 0;
  {
    drivesim::nonrt::TelemetryCsv csv(file);
    for (int row = 0; row < kRows; ++row) {
      for (double& f : fields) {
        switch (rng() % 16) {
          case 0:
          case 1:
            f = uniform(rng) * std::pow(10.0, static_cast<double>(rng() % 12) - 6.0);
            break;
          case 2:
            f = std::signbit(f) ? 0.0 : -0.0;
            break;
          case 3:
            f = std::bit_cast<double>(rng());
            break;
          case 4:
            f = (rng() & 1) ? std::numeric_limits<double>::infinity()
                            : -std::numeric_limits<double>::quiet_NaN();
            break;
          case 5:
            f = static_cast<double>(static_cast<int>(rng() % 2001) - 1000);
            break;
          default:  // unchanged since the last row
            break;
        }
      }
      std::memcpy(reinterpret_cast<char*>(&s.state) + offsetof(shm::VehicleState, x_m),
                  fields.data(), kStateDoubles * sizeof(double));
      std::memcpy(reinterpret_cast<char*>(&s.motion), fields.data() + kStateDoubles,
                  kMotionDoubles * sizeof(double));
      s.state.tick = static_cast<std::uint64_t>(row);
      s.state.sim_time_ns = static_cast<std::int64_t>(row) * 1000000;
      if (rng() % 8 == 0) s.state.gear = static_cast<std::int32_t>(rng() % 8) - 1;
      if (rng() % 8 == 0) s.state.status = static_cast<std::uint32_t>(rng() % 16);
      if (rng() % 8 == 0) s.motion.supervisor_state = static_cast<std::uint8_t>(rng() % 6);
      if (rng() % 4 == 0) s.input.seq += 1;
      s.timing.wake_latency_ns = static_cast<std::int64_t>(rng() % 100000);
      s.timing.compute_ns = static_cast<std::int64_t>(rng() % 3) * 1000;
      const std::uint64_t gap = rng() % 50 == 0 ? rng() % 100 + 1 : 0;
      rows_with_gap += gap > 0;
      lost += gap;
      csv.write(s, gap);

      const std::vector<double> values = drivesim::nonrt::telemetry_values(s, gap);
      ASSERT_EQ(values.size(), names.size());
      char b[64];
      for (std::size_t i = 0; i < values.size(); ++i) {
        if (i) want += ',';
        const auto r =
            integer[i] ? std::to_chars(b, b + sizeof b, static_cast<long long>(values[i]))
                       : std::to_chars(b, b + sizeof b, values[i], std::chars_format::general, 9);
        want.append(b, r.ptr);
      }
      want += '\n';
      if (row == kRows / 2) csv.flush();  // a flush mid-run writes the pending rows once
    }
    EXPECT_EQ(csv.rows(), static_cast<std::uint64_t>(kRows));
    EXPECT_EQ(csv.gaps(), rows_with_gap);
    EXPECT_EQ(csv.lost(), lost);
  }  // the destructor writes the last block
  std::ifstream in(file, std::ios::binary);
  std::stringstream got;
  got << in.rdbuf();
  const std::string text = got.str();
  EXPECT_EQ(text.size(), want.size());
  if (text != want) {
    std::size_t at = 0;
    while (at < text.size() && at < want.size() && text[at] == want[at]) ++at;
    ADD_FAILURE() << "the CSV differs from the reference at byte " << at << ": '"
                  << text.substr(at > 40 ? at - 40 : 0, 80) << "' vs '"
                  << want.substr(at > 40 ? at - 40 : 0, 80) << "'";
  }
  std::printf("%d rows, %zu bytes of CSV identical to the reference\n", kRows, text.size());
  fs::remove_all(dir);
}

TEST(TelemetryCsvText, AnUnwritablePathIsAClearError) {
  try {
    drivesim::nonrt::TelemetryCsv csv("/nonexistent-dir/telemetry.csv");
    FAIL() << "no error";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("/nonexistent-dir/telemetry.csv: cannot write"),
              std::string::npos)
        << e.what();
  }
}

// A full disk shows at flush (or at a block write), naming the file.
TEST(TelemetryCsvText, AFullDiskIsAClearError) {
  drivesim::nonrt::TelemetryCsv csv("/dev/full");
  drivesim::shm::TelemetrySample s{};
  csv.write(s, 0);
  try {
    csv.flush();
    FAIL() << "no error";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("/dev/full: write failed"), std::string::npos) << e.what();
  }
}

}  // namespace
