#include "drivesim/launch/launch_main.hpp"

#include <getopt.h>
#include <limits.h>
#include <unistd.h>

#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <iostream>
#include <optional>
#include <string>

#include "drivesim/config/reader.hpp"
#include "drivesim/config/rig.hpp"
#include "drivesim/launch/launch_file.hpp"
#include "drivesim/launch/supervisor.hpp"
#include "drivesim/version.hpp"

namespace drivesim::launch {

namespace fs = std::filesystem;

namespace {

constexpr const char* kUsage = R"(usage: drivesim launch [options] [LAUNCH_FILE]

Runs the drivesim services of LAUNCH_FILE (default config/launch/sim.toml: the simulated rig)
on a machine without systemd, as the systemd units would (docs/systemd.md): in dependency
order, each notify service started only after the ones it comes after sent READY=1, each with
its own $NOTIFY_SOCKET, a watchdog ($WATCHDOG_USEC) for those with watchdog_s, a service whose
pings stop killed (SIGABRT, then SIGKILL after stop_timeout_s) and restarted by its restart
policy within its start limit. SIGINT or SIGTERM stops every service in reverse order (SIGTERM,
then SIGKILL after stop_timeout_s). Each state change is printed with a UTC timestamp (and
written to LOG_DIR/launch.log); each service's stdout and stderr go to LOG_DIR/NAME.log.

Launch file (TOML):
  [launch]        instance = "sim", log_dir = "…" (relative to the file), stop_timeout_s = 5
  [service.NAME]  command = ["drivesim-core", "--instance", "${instance}", …]  (a bare name is
                  looked up beside this program, then in $PATH; variables ${instance},
                  ${config} (the config/ directory), ${log_dir}, ${run_dir})
                  type = "notify" | "simple", watchdog_s (notify only), ready_timeout_s,
                  restart = "on-failure" | "always" | "no", restart_delay_s,
                  start_limit_burst, start_limit_interval_s, stop_timeout_s,
                  after = ["…"] (ordering), requires = ["…"] (ordering and requirement)

options:
      --instance NAME   the instance, instead of [launch] instance (default "default")
      --log-dir DIR     the log folder, instead of [launch] log_dir (default
                        out/launch/INSTANCE in the working directory)
      --check           validate the launch file, print the start order and exit
  -q, --quiet           state changes to LOG_DIR/launch.log only
  -h, --help            this text
      --version         print the version

exit status: 0 stopped cleanly; 1 a service failed for good (start limit, a required service
failed); 2 usage or launch-file error
)";

fs::path self_dir() {
  char buf[PATH_MAX];
  const ssize_t n = ::readlink("/proc/self/exe", buf, sizeof buf - 1);
  if (n <= 0) return {};
  buf[n] = 0;
  return fs::path(buf).parent_path();
}

}  // namespace

int launch_main(int argc, char** argv) {
  enum { kInstance = 256, kLogDir, kCheck, kVersionOpt };
  static const option longopts[] = {{"instance", required_argument, nullptr, kInstance},
                                    {"log-dir", required_argument, nullptr, kLogDir},
                                    {"check", no_argument, nullptr, kCheck},
                                    {"quiet", no_argument, nullptr, 'q'},
                                    {"help", no_argument, nullptr, 'h'},
                                    {"version", no_argument, nullptr, kVersionOpt},
                                    {nullptr, 0, nullptr, 0}};
  LaunchOverrides ov;
  bool check = false, quiet = false;
  optind = 1;
  opterr = 0;
  int c;
  auto usage_error = [](const std::string& m) {
    std::cerr << "drivesim launch: " << m << "\n(see drivesim launch --help)\n";
    return 2;
  };
  while ((c = getopt_long(argc, argv, ":qh", longopts, nullptr)) != -1) {
    switch (c) {
      case kInstance:
        ov.instance = optarg;
        if (!config::valid_instance_name(*ov.instance)) {
          return usage_error("--instance: '" + *ov.instance +
                             "' must be 1-32 characters of A-Z a-z 0-9 _ -");
        }
        break;
      case kLogDir:
        ov.log_dir = fs::absolute(optarg);
        break;
      case kCheck:
        check = true;
        break;
      case 'q':
        quiet = true;
        break;
      case 'h':
        std::cout << kUsage;
        return 0;
      case kVersionOpt:
        std::cout << "drivesim launch " << kVersion << "\n";
        return 0;
      case ':':
        return usage_error(std::string("option ") + argv[optind - 1] + " needs a value");
      default:
        return usage_error(std::string("unknown option ") + argv[optind - 1]);
    }
  }
  if (argc - optind > 1)
    return usage_error(std::string("unexpected argument '") + argv[optind + 1] + "'");
  const fs::path file =
      optind < argc ? fs::path(argv[optind]) : config::find_shipped_file("config/launch/sim.toml");
  ov.bin_dir = self_dir();

  // The run directory holds the notify sockets (and whatever the services put in ${run_dir}).
  const char* xdg = std::getenv("XDG_RUNTIME_DIR");
  std::string tmpl =
      (xdg && *xdg ? std::string(xdg) : std::string("/tmp")) + "/drivesim-launch.XXXXXX";
  if (!::mkdtemp(tmpl.data())) {
    std::cerr << "drivesim launch: cannot create a run directory " << tmpl << ": "
              << std::strerror(errno) << "\n";
    return 1;
  }
  const fs::path run_dir = tmpl;
  int rc = 0;
  try {
    const LaunchSpec spec = load_launch_file(file, ov, run_dir);
    if (check) {
      std::cout << "launch file " << file.string() << ": instance " << spec.instance << ", logs in "
                << spec.log_dir.string() << "\nstart order:\n";
      for (const auto& s : spec.services) {
        std::cout << "  " << s.name << " (" << to_string(s.type);
        if (s.watchdog_s > 0) std::cout << ", watchdog " << s.watchdog_s << " s";
        std::cout << ", restart " << to_string(s.restart) << ")";
        for (const auto& a : s.argv) std::cout << " " << a;
        std::cout << "\n";
      }
      std::cout << "launch file ok\n";
    } else {
      rc = supervise(spec, SupervisorOptions{run_dir, quiet});
    }
  } catch (const config::ConfigError& e) {
    std::cerr << "drivesim launch: launch file refused: " << e.what() << "\n";
    rc = 2;
  } catch (const std::exception& e) {
    std::cerr << "drivesim launch: " << e.what() << "\n";
    rc = 1;
  }
  std::error_code ec;
  fs::remove_all(run_dir, ec);
  return rc;
}

}  // namespace drivesim::launch
