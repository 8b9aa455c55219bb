#pragma once
// The scenario list: every *.toml in the scenarios folder, with its name, description and
// duration read from the file (an unreadable file is listed with its error, not hidden).

#include <filesystem>
#include <optional>
#include <string>
#include <vector>

namespace drivesim::console {

struct ScenarioEntry {
  std::string file;  // "demo.toml"
  std::filesystem::path path;
  std::string name;  // [scenario] name
  std::string description;
  double duration_s = 0;
  std::string error;  // non-empty: the file does not load (then it cannot be started)
};

std::vector<ScenarioEntry> list_scenarios(const std::filesystem::path& dir);  // sorted by file
const ScenarioEntry* find_scenario(const std::vector<ScenarioEntry>& list, const std::string& file);

}  // namespace drivesim::console
