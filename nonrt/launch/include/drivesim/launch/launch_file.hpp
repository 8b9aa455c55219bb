#pragma once
// The launch file of `drivesim launch` (config/launch/*.toml, docs/systemd.md): the services to
// run where there is no systemd, each with its command line, ordering, notify type, watchdog and
// restart policy, mirroring the systemd units' Type=, WatchdogSec=, Restart=, RestartSec=,
// StartLimitBurst=/StartLimitIntervalSec=, After= and Requires=. Not rt-safe (configure time).

#include <filesystem>
#include <optional>
#include <string>
#include <vector>

namespace drivesim::launch {

enum class ServiceType { kSimple, kNotify };
enum class RestartPolicy { kNo, kOnFailure, kAlways };

const char* to_string(ServiceType t);
const char* to_string(RestartPolicy r);

struct ServiceSpec {
  std::string name;
  std::vector<std::string> argv;  // argv[0] resolved to an executable path
  ServiceType type = ServiceType::kSimple;
  double watchdog_s = 0;  // notify only: WatchdogSec= (0: none) [s]
  double ready_timeout_s =
      30;  // notify only: READY=1 within this, else killed (TimeoutStartSec=) [s]
  RestartPolicy restart = RestartPolicy::kOnFailure;
  double restart_delay_s = 1;          // RestartSec= [s]
  int start_limit_burst = 5;           // StartLimitBurst=: at most this many starts …
  double start_limit_interval_s = 10;  // … within this window (StartLimitIntervalSec=) [s]
  double stop_timeout_s = 5;       // SIGTERM (or the watchdog's SIGABRT) → SIGKILL after this [s]
  std::vector<std::string> after;  // ordering only
  std::vector<std::string> requires_;  // ordering and requirement (`requires`)
  int line = 0;                        // of its table in the file, for messages
};

struct LaunchSpec {
  std::filesystem::path file;
  std::string instance;
  std::filesystem::path log_dir;      // default: ./out/launch/INSTANCE
  std::vector<ServiceSpec> services;  // in start order (dependencies first, else file order)
};

struct LaunchOverrides {
  std::optional<std::string> instance;
  std::optional<std::filesystem::path> log_dir;
  std::filesystem::path bin_dir;  // where bare program names are looked up before $PATH
};

// Parses and validates the file: every key known, every value in range, every command's program
// executable, every dependency a service of the file, no dependency cycle. Variables in command
// words: ${instance}, ${config} (the directory above the launch file's, i.e. config/),
// ${log_dir}, ${run_dir} (a private runtime directory of this launch, given by the caller).
// Throws config::ConfigError "FILE:LINE:COL: key 'service.NAME.FIELD': rule broken".
LaunchSpec load_launch_file(const std::filesystem::path& file, const LaunchOverrides& ov,
                            const std::filesystem::path& run_dir);

}  // namespace drivesim::launch
