#include "drivesim/launch/launch_file.hpp"

#include <unistd.h>

#include <algorithm>
#include <cstdlib>
#include <map>
#include <set>

#include "drivesim/config/reader.hpp"
#include "drivesim/config/rig.hpp"

namespace drivesim::launch {

namespace fs = std::filesystem;
using config::ConfigError;
using config::TableReader;

const char* to_string(ServiceType t) { return t == ServiceType::kNotify ? "notify" : "simple"; }
const char* to_string(RestartPolicy r) {
  switch (r) {
    case RestartPolicy::kNo:
      return "no";
    case RestartPolicy::kOnFailure:
      return "on-failure";
    case RestartPolicy::kAlways:
      return "always";
  }
  return "?";
}

namespace {

const std::vector<std::string> kServiceKeys = {"command",           "type",
                                               "watchdog_s",        "ready_timeout_s",
                                               "restart",           "restart_delay_s",
                                               "start_limit_burst", "start_limit_interval_s",
                                               "stop_timeout_s",    "after",
                                               "requires"};

bool valid_service_name(const std::string& n) {
  if (n.empty() || n.size() > 32) return false;
  return std::all_of(n.begin(), n.end(), [](char c) {
    return (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || (c >= '0' && c <= '9') || c == '-' ||
           c == '_';
  });
}

// An array of strings (at least min_n) at `key` of `tbl`, or empty when absent.
std::vector<std::string> strings(const TableReader& r, const toml::table& tbl, const char* key,
                                 std::size_t min_n) {
  std::vector<std::string> out;
  const toml::node* n = tbl.get(key);
  if (!n) {
    if (min_n > 0) r.fail(key, "missing (an array of strings)");
    return out;
  }
  const toml::array* a = n->as_array();
  if (!a) r.fail(key, "must be an array of strings");
  if (a->size() < min_n) r.fail(key, "must have at least " + std::to_string(min_n) + " element(s)");
  for (std::size_t i = 0; i < a->size(); ++i) {
    const auto* s = (*a)[i].as_string();
    if (!s) r.fail_element(key, i, "must be a string");
    out.push_back(s->get());
  }
  return out;
}

std::string expand(const TableReader& r, const char* key, std::size_t i, const std::string& word,
                   const std::map<std::string, std::string>& vars) {
  std::string out;
  for (std::size_t p = 0; p < word.size();) {
    if (word.compare(p, 2, "${") == 0) {
      const std::size_t e = word.find('}', p);
      if (e == std::string::npos) r.fail_element(key, i, "unterminated '${' in \"" + word + "\"");
      const std::string var = word.substr(p + 2, e - p - 2);
      const auto it = vars.find(var);
      if (it == vars.end()) {
        r.fail_element(key, i,
                       "unknown variable ${" + var +
                           "} (known: ${instance}, ${config}, ${log_dir}, ${run_dir})");
      }
      out += it->second;
      p = e + 1;
    } else {
      out += word[p++];
    }
  }
  return out;
}

bool executable(const fs::path& p) {
  std::error_code ec;
  return fs::is_regular_file(p, ec) && ::access(p.c_str(), X_OK) == 0;
}

// A bare name from bin_dir (the launcher's own directory: the build tree or PREFIX/bin), else
// $PATH.
std::optional<fs::path> resolve_program(const std::string& word, const fs::path& bin_dir) {
  if (word.find('/') != std::string::npos) {
    if (executable(word)) return fs::path(word);
    return std::nullopt;
  }
  if (!bin_dir.empty() && executable(bin_dir / word)) return bin_dir / word;
  const char* path = std::getenv("PATH");
  std::string dirs = path ? path : "/usr/local/bin:/usr/bin:/bin";
  for (std::size_t p = 0; p <= dirs.size();) {
    const std::size_t e = std::min(dirs.find(':', p), dirs.size());
    const fs::path d = dirs.substr(p, e - p);
    if (!d.empty() && executable(d / word)) return d / word;
    p = e + 1;
  }
  return std::nullopt;
}

}  // namespace

LaunchSpec load_launch_file(const fs::path& file, const LaunchOverrides& ov,
                            const fs::path& run_dir) {
  const config::Document doc = config::Document::load(file);
  TableReader root(doc);
  LaunchSpec spec;
  spec.file = file;
  const fs::path file_dir = fs::absolute(file).parent_path();
  double stop_timeout_default = 5;
  {
    auto l = root.optional_table("launch");
    if (l) {
      spec.instance = l->string("instance", "default");
      if (l->has("log_dir")) spec.log_dir = l->path("log_dir");
      stop_timeout_default = l->number("stop_timeout_s", {0.1, 600}, "s", 5);
      l->finish();
      if (!config::valid_instance_name(spec.instance)) {
        l->fail("instance", "'" + spec.instance + "' must be 1-32 characters of A-Z a-z 0-9 _ -");
      }
    } else {
      spec.instance = "default";
    }
  }
  if (ov.instance) spec.instance = *ov.instance;
  if (ov.log_dir) spec.log_dir = *ov.log_dir;
  // Default: beside the caller, one folder per instance (kept after the run, unlike run_dir).
  if (spec.log_dir.empty()) spec.log_dir = fs::current_path() / "out" / "launch" / spec.instance;

  const std::map<std::string, std::string> vars = {{"instance", spec.instance},
                                                   {"config", file_dir.parent_path().string()},
                                                   {"log_dir", fs::absolute(spec.log_dir).string()},
                                                   {"run_dir", run_dir.string()}};

  TableReader services = root.table("service");
  const toml::table& services_tbl = *doc.root().get("service")->as_table();
  std::vector<ServiceSpec> in_file;
  for (const std::string& name : services.keys()) {
    TableReader r = services.table(name);
    if (!valid_service_name(name)) {
      services.fail(name, "service name must be 1-32 characters of A-Z a-z 0-9 _ -");
    }
    const toml::table& tbl = *services_tbl.get(name)->as_table();
    for (const std::string& k : r.keys()) {
      if (std::find(kServiceKeys.begin(), kServiceKeys.end(), k) == kServiceKeys.end()) {
        std::string allowed;
        for (const auto& a : kServiceKeys) allowed += (allowed.empty() ? "" : ", ") + a;
        r.fail(k, "unknown key (allowed: " + allowed + ")");
      }
    }
    ServiceSpec s;
    s.name = name;
    s.line = tbl.source().begin.line;
    const std::vector<std::string> words = strings(r, tbl, "command", 1);
    for (std::size_t i = 0; i < words.size(); ++i)
      s.argv.push_back(expand(r, "command", i, words[i], vars));
    const auto prog = resolve_program(s.argv[0], ov.bin_dir);
    if (!prog) {
      r.fail_element(
          "command", 0,
          "program '" + s.argv[0] + "' not found or not executable" +
              (s.argv[0].find('/') != std::string::npos
                   ? std::string()
                   : " (looked in " +
                         (ov.bin_dir.empty() ? std::string() : ov.bin_dir.string() + " and ") +
                         "$PATH)"));
    }
    s.argv[0] = prog->string();
    s.type = r.choice("type", {"simple", "notify"}, std::string("simple")) == "notify"
                 ? ServiceType::kNotify
                 : ServiceType::kSimple;
    s.watchdog_s = r.number("watchdog_s", {0, 3600}, "s", 0);
    if (s.watchdog_s > 0 && s.watchdog_s < 0.01)
      r.fail("watchdog_s", "must be 0 (none) or at least 0.01 s");
    if (s.watchdog_s > 0 && s.type != ServiceType::kNotify) {
      r.fail("watchdog_s", "a watchdog needs type = \"notify\" (the pings are notify messages)");
    }
    s.ready_timeout_s = r.number("ready_timeout_s", {0.1, 3600}, "s", 30);
    const std::string rp =
        r.choice("restart", {"no", "on-failure", "always"}, std::string("on-failure"));
    s.restart = rp == "no"       ? RestartPolicy::kNo
                : rp == "always" ? RestartPolicy::kAlways
                                 : RestartPolicy::kOnFailure;
    s.restart_delay_s = r.number("restart_delay_s", {0, 3600}, "s", 1);
    s.start_limit_burst = static_cast<int>(r.integer("start_limit_burst", 1, 1000, "starts", 5));
    s.start_limit_interval_s = r.number("start_limit_interval_s", {0, 86400}, "s", 10);
    s.stop_timeout_s = r.number("stop_timeout_s", {0.1, 600}, "s", stop_timeout_default);
    s.after = strings(r, tbl, "after", 0);
    s.requires_ = strings(r, tbl, "requires", 0);
    in_file.push_back(std::move(s));
  }
  services.finish();
  if (in_file.empty()) services.fail("", "no services");

  // Dependencies: each names a service of the file, not itself.
  std::map<std::string, std::size_t> index;
  for (std::size_t i = 0; i < in_file.size(); ++i) index[in_file[i].name] = i;
  for (auto& s : in_file) {
    TableReader r = services.table(s.name);
    for (const char* key : {"after", "requires"}) {
      const auto& deps = std::string(key) == "after" ? s.after : s.requires_;
      for (std::size_t i = 0; i < deps.size(); ++i) {
        if (!index.count(deps[i]))
          r.fail_element(key, i, "'" + deps[i] + "' is not a service of this file");
        if (deps[i] == s.name) r.fail_element(key, i, "a service cannot depend on itself");
      }
    }
  }
  // Start order: dependencies first, else file order (Kahn's algorithm, lowest file index first).
  std::vector<std::set<std::size_t>> deps(in_file.size());
  for (std::size_t i = 0; i < in_file.size(); ++i) {
    for (const auto& d : in_file[i].after) deps[i].insert(index[d]);
    for (const auto& d : in_file[i].requires_) deps[i].insert(index[d]);
  }
  std::vector<bool> placed(in_file.size(), false);
  while (spec.services.size() < in_file.size()) {
    bool progress = false;
    for (std::size_t i = 0; i < in_file.size() && !progress; ++i) {
      if (placed[i]) continue;
      if (std::all_of(deps[i].begin(), deps[i].end(), [&](std::size_t d) { return placed[d]; })) {
        placed[i] = true;
        spec.services.push_back(in_file[i]);
        progress = true;
      }
    }
    if (!progress) {
      std::string cycle;
      for (std::size_t i = 0; i < in_file.size(); ++i) {
        if (!placed[i]) cycle += (cycle.empty() ? "" : ", ") + in_file[i].name;
      }
      const auto first =
          static_cast<std::size_t>(std::find(placed.begin(), placed.end(), false) - placed.begin());
      TableReader r = services.table(in_file[first].name);
      r.fail("", "dependency cycle among: " + cycle);
    }
  }
  return spec;
}

}  // namespace drivesim::launch
