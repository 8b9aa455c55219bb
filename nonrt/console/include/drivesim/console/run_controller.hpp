#pragma once
// Starting and stopping a run of the rig, behind one interface. The implementation,
// ProcessRunController, starts the simulated rig as separate processes, in one of two sets:
//   full    as scripts/demo does: drivesim-rig-sim (the simulated hydraulic platform) on a
//           simulated CAN bus to drivesim-daq (the servo-DAQ bridge), drivesim-core with its
//           actuators behind that link (rig = "daq"), `drivesim record`, and the cab:
//           drivesim-cab-emu (the cab's microcontroller on a pty, playing the scenario's driver)
//           with its host link drivesim-cab, the driver-input producer;
//   simple  drivesim-core with the rig file's in-process simulated platform, `drivesim record`
//           and drivesim-driver (the scenario's driver) as the driver-input producer.
// Called from the console's threads under its own lock: not thread-safe by itself.

#include <sys/types.h>

#include <filesystem>
#include <nlohmann/json.hpp>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

namespace drivesim::console {

struct RunRequest {
  std::string scenario_file;  // "demo.toml" (for the folder name)
  std::filesystem::path scenario_path;
  std::string scenario_name;  // from the file
  double duration_s = 0;      // from the file
  std::string participant;
  std::string notes;
};

struct ChildStatus {
  std::string name;  // "drivesim-core"
  pid_t pid = 0;
  bool running = false;
  int exit_code = -1;       // exit status once ended; 128 + signal when killed by one
  bool terminated = false;  // ended by the controller (the run's end), not by itself
  std::filesystem::path log;
};

struct RunInfo {
  std::string id;  // "<yyyymmdd-HHMMSS>-<scenario stem>"
  std::filesystem::path dir;
  RunRequest request;
  std::string state;  // "running", "stopped" (by the operator), "finished", "failed"
  std::vector<ChildStatus> children;
};

class RunError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

class RunController {
 public:
  virtual ~RunController() = default;
  // Throws RunError when a run is already going or a process cannot be started.
  virtual RunInfo start(const RunRequest& r) = 0;
  // SIGTERM to the run's processes in reverse start order (SIGKILL after a grace period).
  virtual void stop() = 0;
  // Reaps ended processes; a run whose processes have all ended becomes finished or failed.
  virtual void poll() = 0;
  virtual std::optional<RunInfo> current() const = 0;
  // Asks the run's servo-DAQ bridge to home and park the platform (safe_home) or to hand it
  // back to the core (resume). A message saying what was done; throws RunError when the run
  // has no bridge or it refused.
  virtual std::string daq_command(const std::string& what) = 0;
  // Adds an entry to the run's run.json "events" (operator commands, with their time).
  virtual void record_event(const nlohmann::json& event) = 0;
};

enum class RigSet { kSimple, kFull };

struct ProcessRigConfig {
  std::filesystem::path bin_dir;   // where drivesim-core, drivesim-driver, drivesim are
  std::filesystem::path rig_file;  // the rig file the core runs
  RigSet set = RigSet::kSimple;
  std::filesystem::path config_dir;  // the shipped config/ (daq/, cab/ files of the full set)
  std::filesystem::path runs_dir;    // RUNS/<id>/ per run
  std::string instance;
  double grace_s = 3.0;  // SIGTERM → SIGKILL
};

class ProcessRunController final : public RunController {
 public:
  explicit ProcessRunController(ProcessRigConfig cfg);
  ~ProcessRunController() override;  // stops a run still going
  RunInfo start(const RunRequest& r) override;
  void stop() override;
  void poll() override;
  std::optional<RunInfo> current() const override { return run_; }
  std::string daq_command(const std::string& what) override;
  void record_event(const nlohmann::json& event) override;

  // The programs a set needs.
  static std::vector<std::string> programs(RigSet set);

 private:
  pid_t spawn(const std::string& name, const std::vector<std::string>& argv);
  void start_full(const RunRequest& r, const std::string& core_s);
  void wait_for_core(const std::string& core_seg);
  void end_child(ChildStatus& c);
  void write_run_json();

  ProcessRigConfig cfg_;
  std::optional<RunInfo> run_;
  nlohmann::json run_json_;
};

// "drivesim-console 0.1.0", the UTC time as ISO 8601, the folder-name stamp.
std::string utc_iso8601_now();
std::string utc_stamp_now();  // yyyymmdd-HHMMSS

// The full set's rig file: the rig file's text with its relative paths made absolute (against
// rig_dir) and its actuators behind the DAQ link (rig = "daq", feedback timeout 20 ms for a
// workstation's scheduling), as scripts/demo writes it. Pure: for the tests.
std::string full_rig_text(const std::string& rig_text, const std::filesystem::path& rig_dir);
// A DAQ or rig-sim bus file with its platform path absolute and its two sockets in run_dir.
std::string bus_file_text(const std::string& text, const std::filesystem::path& config_dir,
                          const std::filesystem::path& run_dir);

}  // namespace drivesim::console
