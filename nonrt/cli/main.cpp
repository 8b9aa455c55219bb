// drivesim: the command-line tool for everything that is not a long-running process.

#include <cstring>
#include <iostream>
#include <string>

#include "commands.hpp"
#include "drivesim/latency/report.hpp"
#include "drivesim/launch/launch_main.hpp"
#include "drivesim/motion_cli/cueing_report_cmd.hpp"
#include "drivesim/motion_cli/kinematics_cmd.hpp"
#include "drivesim/recorder/export.hpp"
#include "drivesim/report/summary.hpp"
#include "drivesim/studies/integrators_study.hpp"
#include "drivesim/version.hpp"

namespace {

constexpr const char* kUsage = R"(usage: drivesim COMMAND [options]

commands:
  latency-report     print a core's latency histograms (live or from a file) in cyclictest's
                     format with percentiles, write an SVG plot, or compare two runs
  offline            run a scenario through the core's whole pipeline (vehicle, washout, IK,
                     PID, simulated rig) in stepped time, faster than real time, to CSV
  launch             run the rig's services without systemd (a launch file: dependency order,
                     the sd_notify READY/watchdog protocol, restart policies)
  record             record a running core's telemetry to CSV
  export             convert a recording (DIR/recording.mcap) to CSV: export DIR --csv
  summary            a one-page HTML summary of a run folder (key figures and plots):
                     summary DIR
  status             show a running core's state and counters
  plot               draw a telemetry CSV as an SVG figure (path, speed, steering, pedals)
  integrators-study  the seed paper's integration-method study: error, phase lag, stability
                     limit and cost per step of Euler, Heun, Adams-Bashforth 2-4 and RK4
  vehicle-info       a vehicle file's key figures as JSON (mass, axles, tracks, cornering
                     stiffnesses, steering ratio, predicted understeer gradient)
  ik                 motion platform inverse kinematics: pose → six strut lengths, or the
                     geometry as JSON (--geometry)
  fk                 motion platform forward kinematics: six strut lengths → pose
  cueing-report      motion-cueing quality of a run: specific-force RMSE and correlation per
                     axis, time at limits, tilt rate, false cues
  version            print the version

`drivesim COMMAND --help` describes each command. The long-running processes are separate
programs: drivesim-core (the real-time core), drivesim-driver (the virtual driver),
drivesim-recorder (MCAP recording of a live run) and the rig's peers (README).
)";

}  // namespace

int main(int argc, char** argv) {
  if (argc < 2) {
    std::cerr << kUsage;
    return 2;
  }
  const std::string cmd = argv[1];
  if (cmd == "-h" || cmd == "--help" || cmd == "help") {
    std::cout << kUsage;
    return 0;
  }
  if (cmd == "version" || cmd == "--version") {
    std::cout << "drivesim " << drivesim::kVersion << "\n";
    return 0;
  }
  if (cmd == "latency-report") return drivesim::latency::latency_report_main(argc - 1, argv + 1);
  if (cmd == "offline") return drivesim::cli::offline_main(argc - 1, argv + 1);
  if (cmd == "launch") return drivesim::launch::launch_main(argc - 1, argv + 1);
  if (cmd == "record") return drivesim::cli::record_main(argc - 1, argv + 1);
  if (cmd == "summary") return drivesim::report::summary_main(argc - 1, argv + 1);
  if (cmd == "export") return drivesim::recorder::export_main(argc - 1, argv + 1);
  if (cmd == "status") return drivesim::cli::status_main(argc - 1, argv + 1);
  if (cmd == "plot") return drivesim::cli::plot_main(argc - 1, argv + 1);
  if (cmd == "vehicle-info") return drivesim::cli::vehicle_info_main(argc - 1, argv + 1);
  if (cmd == "ik") return drivesim::motion_cli::ik_main(argc - 1, argv + 1);
  if (cmd == "fk") return drivesim::motion_cli::fk_main(argc - 1, argv + 1);
  if (cmd == "cueing-report") return drivesim::motion_cli::cueing_report_main(argc - 1, argv + 1);
  if (cmd == "integrators-study") {
    return drivesim::studies::integrators_study_main(argc - 1, argv + 1);
  }
  std::cerr << "drivesim: unknown command '" << cmd << "'\n(see drivesim --help)\n";
  return 2;
}
