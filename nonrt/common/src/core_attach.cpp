#include "drivesim/nonrt/core_attach.hpp"

#include <bit>
#include <charconv>
#include <cmath>
#include <iterator>
#include <limits>
#include <memory>
#include <vector>

// Debian's libdragonbox-dev; its CMake target puts the versioned include directory on the path.
#include <dragonbox/dragonbox.h>

#include <cerrno>
#include <cstring>
#include <ctime>
#include <iostream>
#include <stdexcept>

namespace drivesim::nonrt {

shm::Segment attach_core(const std::string& instance, double wait_s, bool verbose) {
  const std::string name = shm::core_segment_name(instance);
  timespec start{};
  clock_gettime(CLOCK_MONOTONIC, &start);
  bool said = false;
  for (;;) {
    try {
      return shm::Segment::open(name, shm::kCoreMagic, shm::kLayoutVersion,
                                sizeof(shm::CoreSegment));
    } catch (const shm::SegmentError& e) {
      const bool retryable = e.code() == shm::SegmentError::Code::kNotFound ||
                             e.code() == shm::SegmentError::Code::kNotReady;
      timespec now{};
      clock_gettime(CLOCK_MONOTONIC, &now);
      const double elapsed = static_cast<double>(now.tv_sec - start.tv_sec) +
                             1e-9 * static_cast<double>(now.tv_nsec - start.tv_nsec);
      if (!retryable || elapsed >= wait_s) {
        if (e.code() == shm::SegmentError::Code::kNotFound) {
          throw shm::SegmentError(e.code(), "no running drivesim-core for instance '" + instance +
                                                "' (" + e.what() + ")");
        }
        throw;
      }
      if (verbose && !said) {
        std::cerr << "waiting up to " << wait_s << " s for drivesim-core (instance '" << instance
                  << "') ...\n";
        said = true;
      }
      timespec ts{0, 20000000};
      nanosleep(&ts, nullptr);
    }
  }
}

bool core_running(const shm::Segment& seg) {
  const auto state = seg.as<shm::CoreSegment>().status.run_state.load(std::memory_order_acquire);
  return state != static_cast<std::uint32_t>(shm::CoreRunState::kStopped) && seg.writer_alive();
}

namespace {

constexpr std::uint64_t kPow10[] = {1ULL,
                                    10ULL,
                                    100ULL,
                                    1000ULL,
                                    10000ULL,
                                    100000ULL,
                                    1000000ULL,
                                    10000000ULL,
                                    100000000ULL,
                                    1000000000ULL,
                                    10000000000ULL,
                                    100000000000ULL,
                                    1000000000000ULL,
                                    10000000000000ULL,
                                    100000000000000ULL,
                                    1000000000000000ULL,
                                    10000000000000000ULL,
                                    100000000000000000ULL};

// The number of decimal digits of u >= 1: log10 from the bit width (1233/4096 ~ log10 2), then
// one comparison.
int decimal_digits(std::uint64_t u) noexcept {
  const int t = (static_cast<int>(std::bit_width(u)) * 1233) >> 12;
  return t + (u >= kPow10[t] ? 1 : 0);
}

constexpr char kDigitPairs[] =
    "00010203040506070809101112131415161718192021222324252627282930313233343536373839"
    "40414243444546474849505152535455565758596061626364656667686970717273747576777879"
    "8081828384858687888990919293949596979899";

}  // namespace

// The nine decimal digits of 10^8 <= u < 10^9 into d[0, 9), with no division: u / 10^8 as a
// 32.32 fixed-point number (rounded up, off by less than 9 · 2^-32), whose integer part is the
// first digit; each multiplication of the fraction by 100 brings the next two into the integer
// part. The error grows by 100 each time and stays below 2^-32 · 9e8 < 1 unit of the last pair,
// so every digit is exact (checked for every u in the range by the tests).
void detail::write_nine_digits(char* d, std::uint32_t u) noexcept {
  std::uint64_t f = ((std::uint64_t{u} * 1441151881u) >> 25) + 1;  // 1441151881 = ⌈2^57 / 10^8⌉
  d[0] = static_cast<char>('0' + (f >> 32));
#pragma GCC unroll 4
  for (int i = 1; i < 9; i += 2) {
    f = (f & 0xffffffffu) * 100;
    std::memcpy(d + i, kDigitPairs + 2 * (f >> 32), 2);
  }
}

namespace {

// How many of the nine digits are left without the trailing zeros (the first is never 0): the
// last eight read as one word, whose high zero bytes (after subtracting '0's) are those zeros.
int nine_digits_length(const char* d) noexcept {
  std::uint64_t w;
  std::memcpy(&w, d + 1, 8);
  w ^= 0x3030303030303030u;  // '0' -> 0
  static_assert(std::endian::native == std::endian::little, "the last digit is the high byte");
  return w == 0 ? 1 : 9 - std::countl_zero(w) / 8;
}

char* to_chars_g9(char* first, char* last, double v) noexcept {
  return std::to_chars(first, last, v, std::chars_format::general, 9).ptr;
}

// The powers of ten a double holds exactly (10^22 < 2^53 · 2^22).
constexpr double kPow10Exact[] = {1e0,  1e1,  1e2,  1e3,  1e4,  1e5,  1e6,  1e7,
                                  1e8,  1e9,  1e10, 1e11, 1e12, 1e13, 1e14, 1e15,
                                  1e16, 1e17, 1e18, 1e19, 1e20, 1e21, 1e22};

// a * 10^k in one correctly rounded operation, for |k| <= 22 (10^|k| exact).
inline double scale_pow10(double a, int k) noexcept {
  return k >= 0 ? a * kPow10Exact[k] : a / kPow10Exact[-k];
}

// The 9 significant digits of a normal a > 0, correctly rounded, as sig (10^8 <= sig <= 10^9)
// times 10^e, from one scaling y = a · 10^(8-x) into [10^8, 10^9) (x the decimal exponent of a)
// when 10^(8-x) is exact: y is then within half an ulp of the exact product, at most 2^-24 for
// y < 2^30, and the exact product rounds to the integer y rounds to unless y lies within that
// of a half-integer. Then (about one value in 10^7) and outside |8-x| <= 22 (|a| below ~1e-14
// or above ~1e30) it returns false and the caller takes the shortest digits instead.
[[gnu::always_inline]] inline bool nine_digits_by_scaling(double a, std::uint64_t& sig,
                                                          int& e) noexcept {
  const int e2 = static_cast<int>((std::bit_cast<std::uint64_t>(a) >> 52) & 0x7ff) - 1023;
  // x0 = floor(e2 · log10 2) <= log10 a < x0 + 1 + log10 2 (Dragonbox's floor_log10_pow2).
  int x = (e2 * 315653) >> 20;
  int k = 8 - x;
  if (k < -22 || k > 22) return false;
  double y = scale_pow10(a, k);  // >= 10^8 since a >= 2^e2 >= 10^x
  if (y >= 1e9) {                // a >= 10^(x+1): one digit fewer after the point
    ++x;
    if (--k < -22) return false;
    y = scale_pow10(a, k);
  }
  const auto whole = static_cast<std::uint64_t>(y);    // y < 10^9: truncation is floor
  const double frac = y - static_cast<double>(whole);  // exact: both within a factor of 2
  if (std::fabs(frac - 0.5) <= 0x1p-22) return false;  // a 9-digit midpoint is too close to call
  sig = whole + (frac > 0.5 ? 1 : 0);  // 10^9 when y rounds up past 999999999 (the caller's)
  e = x - 8;
  return true;
}

}  // namespace

// Why rounding the shortest digits s (n of them, trailing zeros removed) gives the correctly
// rounded 9 digits of the exact value v: s lies in v's rounding interval (within half an ulp).
// If n <= 9, s is a 9-digit number that close to v, and 9-digit numbers are >= 1e-9 apart
// relative to at most 2.2e-16 for the ulp of a normal double, so it is the nearest one. If n >= 10
// and rounding s differed from rounding v, a 9-digit midpoint M (at most 10 digits) would lie
// between v and s, inside the interval, and closer to v than s: Dragonbox would have returned M
// (fewer digits, or as few and closer). So only s == M itself is undecided: then v is just above,
// below or on M, and to_chars (exact) decides, half to even as printf.
namespace {

// format_g9's body, inlined into the row writer (a call per value costs ~10 instructions).
[[gnu::always_inline]] inline char* format_g9_impl(char* first, char* last, double v) noexcept {
  // One test of the exponent field for what is not a normal number: 0 (zeros and subnormals)
  // and 0x7ff (infinities and NaNs).
  const auto bits = std::bit_cast<std::uint64_t>(v);
  const auto biased_exponent = static_cast<unsigned>((bits >> 52) & 0x7ff);
  if (last - first < kG9MaxChars || biased_exponent - 1 >= 0x7fe) {
    if (last - first >= kG9MaxChars && (bits << 1) == 0) {  // ±0
      char* p = first;
      if (bits != 0) *p++ = '-';
      *p++ = '0';
      return p;
    }
    // Subnormals too: their ulp is no longer small against the 9-digit spacing (see above).
    return to_chars_g9(first, last, v);
  }
  char* p = first;
  if (bits >> 63) *p++ = '-';
  std::uint64_t sig;  // |v| ~ sig * 10^e
  int e;
  if (!nine_digits_by_scaling(std::fabs(v), sig, e)) {
    const auto d =
        jkj::dragonbox::to_decimal(std::fabs(v), jkj::dragonbox::policy::trailing_zero::remove);
    sig = d.significand;
    e = d.exponent;
    const int n = decimal_digits(sig);
    if (n > 9) {
      const std::uint64_t div = kPow10[n - 9], rem = sig % div, half = div / 2;
      if (rem == half) return to_chars_g9(first, last, v);
      sig = sig / div + (rem > half ? 1 : 0);
      e += n - 9;
    } else {  // fewer digits: padded with zeros to nine (dropped again below)
      sig *= kPow10[9 - n];
      e -= 9 - n;
    }
  }
  if (sig == kPow10[9]) {  // 999999999|6 rounds up to 1000000000 = 100000000e1
    sig = kPow10[8];
    ++e;
  }
  // From here on fixed-size blocks are copied (cheaper than copies of the exact length) and p
  // moves by the real length: at most 18 bytes from `first` are touched, within kG9MaxChars.
  char digits[16] = {};
  detail::write_nine_digits(digits, static_cast<std::uint32_t>(sig));
  const int n = nine_digits_length(digits);  // %g drops trailing zeros
  const int x = e + 8;     // the exponent of the leading digit, as %g decides on it
  if (x < -4 || x >= 9) {  // d.ddddddddde+XX
    *p++ = digits[0];
    if (n > 1) {
      *p++ = '.';
      std::memcpy(p, digits + 1, 8);
      p += n - 1;
    }
    *p++ = 'e';
    *p++ = x < 0 ? '-' : '+';
    int ax = x < 0 ? -x : x;  // <= 308 for a normal double; at least two digits
    if (ax >= 100) {
      *p++ = static_cast<char>('0' + ax / 100);
      ax %= 100;
    }
    std::memcpy(p, kDigitPairs + 2 * ax, 2);
    return p + 2;
  }
  if (x < 0) {  // 0.000ddddddddd
    std::memcpy(p, "0.000", 5);
    p += 1 - x;
    std::memcpy(p, digits, 9);
    return p + n;
  }
  std::memcpy(p, digits, 9);
  if (n <= x + 1) {  // an integer: the digits, then zeros up to the point
    std::memcpy(p + n, "00000000", 8);
    return p + x + 1;
  }
  p += x + 1;  // ddd.dddddd
  *p++ = '.';
  std::memcpy(p, digits + x + 1, 8);
  return p + (n - x - 1);
}

}  // namespace

char* format_g9(char* first, char* last, double v) noexcept {
  return format_g9_impl(first, last, v);
}

namespace {

// Every column once: its name and how it is read from a sample (and the gap before it). The
// first columns are the batch-run contract (docs/telemetry.md); the rest are diagnostics.
struct Column {
  const char* name;
  double (*get)(const shm::TelemetrySample&, std::uint64_t gap);
  bool integer;
};

#define COLUMN(name, expr, integer)                                    \
  {                                                                    \
    name,                                                              \
        [](const shm::TelemetrySample& s, std::uint64_t g) -> double { \
          (void)s;                                                     \
          (void)g;                                                     \
          return static_cast<double>(expr);                            \
        },                                                             \
        integer                                                        \
  }
#define COL(name, expr) COLUMN(name, expr, false)
#define ICOL(name, expr) COLUMN(name, expr, true)

constexpr double kRadpsToRpm = 60.0 / (2.0 * 3.14159265358979323846);

const Column kColumns[] = {
    COL("t_s", static_cast<double>(s.state.sim_time_ns) * 1e-9),
    COL("x_m", s.state.x_m),
    COL("y_m", s.state.y_m),
    COL("z_m", s.state.z_m),
    COL("roll_rad", s.state.roll_rad),
    COL("pitch_rad", s.state.pitch_rad),
    COL("yaw_rad", s.state.yaw_rad),
    COL("vx_mps", s.state.vx_mps),
    COL("vy_mps", s.state.vy_mps),
    COL("vz_mps", s.state.vz_mps),
    COL("roll_rate_radps", s.state.roll_rate_radps),
    COL("pitch_rate_radps", s.state.pitch_rate_radps),
    COL("yaw_rate_radps", s.state.yaw_rate_radps),
    COL("ax_mps2", s.state.head_fx_mps2),
    COL("ay_mps2", s.state.head_fy_mps2),
    COL("az_mps2", s.state.head_fz_mps2),
    COL("speed_mps", std::hypot(s.state.vx_mps, s.state.vy_mps)),
    COL("steer_wheel_rad", s.state.steering_wheel_angle_rad),
    COL("throttle", s.state.throttle),
    COL("brake", s.state.brake),
    ICOL("gear", s.state.gear),
    COL("engine_rpm", s.state.engine_speed_radps* kRadpsToRpm),
    ICOL("fault", s.state.status | (static_cast<std::uint32_t>(s.motion.latched_fault) << 8)),
    COL("plat_x_m", s.motion.pose[0]),
    COL("plat_y_m", s.motion.pose[1]),
    COL("plat_z_m", s.motion.pose[2]),
    COL("plat_roll_rad", s.motion.pose[3]),
    COL("plat_pitch_rad", s.motion.pose[4]),
    COL("plat_yaw_rad", s.motion.pose[5]),
    COL("plat_fx_mps2", s.motion.specific_force_mps2[0]),
    COL("plat_fy_mps2", s.motion.specific_force_mps2[1]),
    COL("plat_fz_mps2", s.motion.specific_force_mps2[2]),
    COL("len_cmd_1_m", s.motion.length_cmd_m[0]),
    COL("len_cmd_2_m", s.motion.length_cmd_m[1]),
    COL("len_cmd_3_m", s.motion.length_cmd_m[2]),
    COL("len_cmd_4_m", s.motion.length_cmd_m[3]),
    COL("len_cmd_5_m", s.motion.length_cmd_m[4]),
    COL("len_cmd_6_m", s.motion.length_cmd_m[5]),
    COL("len_meas_1_m", s.motion.length_meas_m[0]),
    COL("len_meas_2_m", s.motion.length_meas_m[1]),
    COL("len_meas_3_m", s.motion.length_meas_m[2]),
    COL("len_meas_4_m", s.motion.length_meas_m[3]),
    COL("len_meas_5_m", s.motion.length_meas_m[4]),
    COL("len_meas_6_m", s.motion.length_meas_m[5]),
    COL("valve_1", s.motion.valve_cmd[0]),
    COL("valve_2", s.motion.valve_cmd[1]),
    COL("valve_3", s.motion.valve_cmd[2]),
    COL("valve_4", s.motion.valve_cmd[3]),
    COL("valve_5", s.motion.valve_cmd[4]),
    COL("valve_6", s.motion.valve_cmd[5]),
    ICOL("homing", s.motion.homing),
    // Diagnostics.
    ICOL("tick", s.state.tick),
    ICOL("gap_before", g),
    COL("cg_ax_mps2", s.state.ax_mps2),
    COL("cg_ay_mps2", s.state.ay_mps2),
    COL("cg_az_mps2", s.state.az_mps2),
    COL("road_wheel_angle_rad", s.state.road_wheel_angle_rad),
    COL("steering_torque_nm", s.state.steering_torque_nm),
    COL("slip_ratio_max", s.state.slip_ratio_max),
    COL("slip_angle_max_rad", s.state.slip_angle_max_rad),
    COL("distance_m", s.state.distance_m),
    ICOL("motion_state", s.motion.supervisor_state),
    ICOL("daq_engaged", s.motion.daq_engaged),
    ICOL("envelope_limited", s.motion.envelope_limited),
    ICOL("strut_limited", s.motion.strut_limited),
    ICOL("input_seq", s.input.seq),
    COL("wake_latency_us", static_cast<double>(s.timing.wake_latency_ns) * 1e-3),
    COL("compute_us", static_cast<double>(s.timing.compute_ns) * 1e-3),
    ICOL("overruns", s.timing.overruns),
};
#undef COL
#undef ICOL
#undef COLUMN

}  // namespace

std::vector<std::string> telemetry_columns() {
  std::vector<std::string> names;
  for (const Column& c : kColumns) names.emplace_back(c.name);
  return names;
}

std::vector<double> telemetry_values(const shm::TelemetrySample& s, std::uint64_t gap_before) {
  std::vector<double> values;
  for (const Column& c : kColumns) values.push_back(c.get(s, gap_before));
  return values;
}

std::vector<bool> telemetry_integer_columns() {
  std::vector<bool> integer;
  for (const Column& c : kColumns) integer.push_back(c.integer);
  return integer;
}

namespace {
constexpr std::size_t kColumnCount = std::size(kColumns);
// A row's longest text: every column at its widest, a separator each, the newline.
constexpr std::size_t kMaxRowChars = kColumnCount * (static_cast<std::size_t>(kG9MaxChars) + 1) + 1;
constexpr std::size_t kBufferChars = 64 * 1024;
static_assert(kBufferChars > 4 * kMaxRowChars);
}  // namespace

// The text is kept in a fixed block so that a hit copies a constant size (no call to memcpy).
struct TelemetryCsv::CachedText {
  std::uint64_t bits = 0;
  std::uint32_t size = 0;  // 0: nothing cached yet
  char text[kG9MaxChars];
};

TelemetryCsv::TelemetryCsv(const std::filesystem::path& file)
    : path_(file),
      buf_(std::make_unique<char[]>(kBufferChars + kG9MaxChars)),
      cache_(std::make_unique<CachedText[]>(kColumnCount)) {
  f_ = std::fopen(file.c_str(), "w");
  if (!f_) {
    throw std::runtime_error(file.string() + ": cannot write telemetry: " + std::strerror(errno));
  }
  std::string header;
  for (const Column& c : kColumns) {
    if (!header.empty()) header += ',';
    header += c.name;
  }
  header += '\n';
  std::fputs(header.c_str(), f_);
}

TelemetryCsv::~TelemetryCsv() {
  if (f_) {
    drain();
    std::fclose(f_);
  }
}

bool TelemetryCsv::drain() noexcept {
  const std::size_t n = used_;
  used_ = 0;
  return n == 0 || std::fwrite(buf_.get(), 1, n, f_) == n;
}

void TelemetryCsv::write(const shm::TelemetrySample& s, std::uint64_t gap_before) {
  if (kBufferChars - used_ < kMaxRowChars && !drain()) {
    throw std::runtime_error(path_.string() + ": write failed: " + std::strerror(errno));
  }
  char* p = buf_.get() + used_;
  // The buffer has kG9MaxChars of slack past kBufferChars, so a cached text can be copied whole.
  char* const end = buf_.get() + kBufferChars + kG9MaxChars;
  for (std::size_t i = 0; i < kColumnCount; ++i) {
    const Column& c = kColumns[i];
    if (i > 0) *p++ = ',';
    const double v = c.get(s, gap_before);
    CachedText& cached = cache_[i];
    const auto bits = std::bit_cast<std::uint64_t>(v);
    if (cached.size != 0 && cached.bits == bits) {
      std::memcpy(p, cached.text, sizeof cached.text);
      p += cached.size;
      continue;
    }
    char* const q = c.integer ? std::to_chars(p, end, static_cast<long long>(v)).ptr
                              : format_g9_impl(p, end, v);
    cached.bits = bits;
    cached.size = static_cast<std::uint32_t>(q - p);
    std::memcpy(cached.text, p, sizeof cached.text);  // whole block: within the buffer's slack
    p = q;
  }
  *p++ = '\n';
  used_ = static_cast<std::size_t>(p - buf_.get());
  ++rows_;
  if (gap_before > 0) {
    ++gaps_;
    lost_ += gap_before;
  }
}

void TelemetryCsv::flush() {
  if (!drain() || std::fflush(f_) != 0) {
    throw std::runtime_error(path_.string() + ": write failed: " + std::strerror(errno));
  }
}

}  // namespace drivesim::nonrt
