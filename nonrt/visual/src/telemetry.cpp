#include "drivesim/visual/telemetry.hpp"

#include <charconv>
#include <cmath>
#include <fstream>
#include <numbers>
#include <optional>
#include <string>
#include <string_view>

namespace drivesim::visual {

namespace {

std::vector<std::string_view> split(std::string_view line) {
  std::vector<std::string_view> out;
  std::size_t b = 0;
  for (;;) {
    const std::size_t e = line.find(',', b);
    out.push_back(line.substr(b, e == std::string_view::npos ? std::string_view::npos : e - b));
    if (e == std::string_view::npos) break;
    b = e + 1;
  }
  return out;
}

double unwrap(double prev, double a) noexcept {
  return prev + std::remainder(a - prev, 2 * std::numbers::pi);
}

}  // namespace

PoseTrack read_pose_track(const std::filesystem::path& csv) {
  std::ifstream in(csv);
  if (!in) throw TelemetryError(csv.string() + ": cannot open");
  std::string line;
  if (!std::getline(in, line)) throw TelemetryError(csv.string() + ": empty file");
  if (!line.empty() && line.back() == '\r') line.pop_back();
  const auto header = split(line);
  auto column = [&](std::string_view name, bool required) -> std::optional<std::size_t> {
    for (std::size_t i = 0; i < header.size(); ++i) {
      if (header[i] == name) return i;
    }
    if (required)
      throw TelemetryError(csv.string() + ": missing column '" + std::string(name) + "'");
    return std::nullopt;
  };
  const char* req[] = {"t_s", "x_m", "y_m", "z_m", "roll_rad", "pitch_rad", "yaw_rad"};
  const char* opt[] = {"vx_mps",          "vy_mps",           "vz_mps",
                       "roll_rate_radps", "pitch_rate_radps", "yaw_rate_radps",
                       "cg_ax_mps2",      "cg_ay_mps2",       "cg_az_mps2"};
  std::size_t ri[7];
  for (int i = 0; i < 7; ++i) ri[i] = *column(req[i], true);
  std::optional<std::size_t> oi[9];
  for (int i = 0; i < 9; ++i) oi[i] = column(opt[i], false);

  PoseTrack track;
  std::size_t lineno = 1;
  while (std::getline(in, line)) {
    ++lineno;
    if (!line.empty() && line.back() == '\r') line.pop_back();
    if (line.empty()) continue;
    const auto f = split(line);
    auto num = [&](std::size_t i, const char* name) {
      if (i >= f.size()) {
        throw TelemetryError(csv.string() + ":" + std::to_string(lineno) + ": column '" + name +
                             "': missing value");
      }
      double v = 0;
      const auto r = std::from_chars(f[i].data(), f[i].data() + f[i].size(), v);
      if (r.ec != std::errc() || !std::isfinite(v)) {
        throw TelemetryError(csv.string() + ":" + std::to_string(lineno) + ": column '" + name +
                             "': not a finite number");
      }
      return v;
    };
    PoseSample s;
    s.t_s = num(ri[0], req[0]);
    s.pose = {num(ri[1], req[1]), num(ri[2], req[2]), num(ri[3], req[3]),
              num(ri[4], req[4]), num(ri[5], req[5]), num(ri[6], req[6])};
    double o[9] = {};
    for (int i = 0; i < 9; ++i) o[i] = oi[i] ? num(*oi[i], opt[i]) : 0.0;
    s.motion = {o[0], o[1], o[2], o[3], o[4], o[5], o[6], o[7], o[8]};
    if (!track.samples.empty()) {
      const auto& prev = track.samples.back();
      if (!(s.t_s > prev.t_s)) {
        throw TelemetryError(csv.string() + ":" + std::to_string(lineno) +
                             ": column 't_s': not strictly increasing");
      }
      s.pose.roll_rad = unwrap(prev.pose.roll_rad, s.pose.roll_rad);
      s.pose.pitch_rad = unwrap(prev.pose.pitch_rad, s.pose.pitch_rad);
      s.pose.yaw_rad = unwrap(prev.pose.yaw_rad, s.pose.yaw_rad);
    }
    track.samples.push_back(s);
  }
  if (track.samples.empty()) throw TelemetryError(csv.string() + ": no rows");
  return track;
}

Pose PoseTrack::at(double t, std::size_t& cursor) const noexcept {
  if (samples.empty()) return {};
  if (t <= samples.front().t_s) return samples.front().pose;
  if (t >= samples.back().t_s) return samples.back().pose;
  if (cursor >= samples.size() || samples[cursor].t_s > t) cursor = 0;
  while (cursor + 1 < samples.size() && samples[cursor + 1].t_s <= t) ++cursor;
  const PoseSample& a = samples[cursor];
  const PoseSample& b = samples[std::min(cursor + 1, samples.size() - 1)];
  const double u = b.t_s > a.t_s ? (t - a.t_s) / (b.t_s - a.t_s) : 0.0;
  auto lerp = [u](double p, double q) { return p + u * (q - p); };
  return {lerp(a.pose.x_m, b.pose.x_m),
          lerp(a.pose.y_m, b.pose.y_m),
          lerp(a.pose.z_m, b.pose.z_m),
          lerp(a.pose.roll_rad, b.pose.roll_rad),
          lerp(a.pose.pitch_rad, b.pose.pitch_rad),
          lerp(a.pose.yaw_rad, b.pose.yaw_rad)};
}

}  // namespace drivesim::visual
