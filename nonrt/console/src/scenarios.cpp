#include "drivesim/console/scenarios.hpp"

#include <algorithm>
#include <exception>

#include "drivesim/driver/scenario.hpp"

namespace drivesim::console {

std::vector<ScenarioEntry> list_scenarios(const std::filesystem::path& dir) {
  std::vector<ScenarioEntry> out;
  std::error_code ec;
  for (const auto& e : std::filesystem::directory_iterator(dir, ec)) {
    if (!e.is_regular_file() || e.path().extension() != ".toml") continue;
    ScenarioEntry s;
    s.file = e.path().filename().string();
    s.path = std::filesystem::absolute(e.path());
    try {
      const driver::Scenario sc = driver::load_scenario(e.path());
      s.name = sc.name.empty() ? e.path().stem().string() : sc.name;
      s.description = sc.description;
      s.duration_s = sc.duration_s;
    } catch (const std::exception& ex) {
      s.name = e.path().stem().string();
      s.error = ex.what();
    }
    out.push_back(std::move(s));
  }
  std::sort(out.begin(), out.end(), [](const auto& a, const auto& b) { return a.file < b.file; });
  return out;
}

const ScenarioEntry* find_scenario(const std::vector<ScenarioEntry>& list,
                                   const std::string& file) {
  for (const auto& s : list)
    if (s.file == file) return &s;
  return nullptr;
}

}  // namespace drivesim::console
