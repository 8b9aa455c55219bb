#pragma once
// The console itself: civetweb serving the page and its files, the WebSocket /ws (status at
// 10 Hz, plot samples at 50 Hz, histograms at 1 Hz, events, command replies) and the REST
// endpoints (GET /api/info, /api/status, /api/scenarios; POST /api/command), with the run
// controller and the operator mailbox behind the commands.

#include <sys/types.h>

#include <atomic>
#include <deque>
#include <filesystem>
#include <memory>
#include <mutex>
#include <nlohmann/json.hpp>
#include <optional>
#include <set>
#include <string>
#include <thread>

#include "drivesim/console/data_source.hpp"
#include "drivesim/console/operator_mailbox.hpp"
#include "drivesim/console/protocol.hpp"
#include "drivesim/console/run_controller.hpp"
#include "drivesim/console/scenarios.hpp"

struct mg_context;
struct mg_connection;

namespace drivesim::shm {
struct CoreSegment;
}

namespace drivesim::console {

// Ends the e-stop's hold on the driver-input ring. The source gives the core's segment.
class ShmSource;

struct ConsoleConfig {
  ListenAddress listen;
  std::optional<std::string> token;
  std::string instance;
  std::filesystem::path scenarios_dir;
  std::filesystem::path web_root;  // index.html, app.js, style.css, node_modules/uplot
  bool quiet = false;
};

class Console {
 public:
  // Starts serving; throws std::runtime_error when civetweb cannot listen. `data` gives the
  // status, plots, histograms and events (the shm or the DDS source); `local` is this machine's
  // core segment, which the e-stop's hold of the driver-input ring needs (with the shm source
  // the same object as `data`).
  Console(ConsoleConfig cfg, DataSource& data, ShmSource& local, RunController& runs,
          OperatorMailbox& mailbox);
  ~Console();
  Console(const Console&) = delete;
  Console& operator=(const Console&) = delete;

  int port() const noexcept { return port_; }  // the port actually bound
  bool plots_available() const;
  // Runs one command (from the WebSocket or REST); the reply object ({"ok": …}).
  nlohmann::json execute(const std::string& text, const std::string& header_token);
  nlohmann::json info() const;
  nlohmann::json scenarios_json();
  std::string last_status() const;
  void log_event(const std::string& level, const std::string& text);

  // civetweb callbacks (public for the C trampolines).
  int on_http(mg_connection* conn);
  int on_ws_connect(const mg_connection* conn);
  void on_ws_ready(mg_connection* conn);
  int on_ws_data(mg_connection* conn, int bits, char* data, std::size_t len);
  void on_ws_close(const mg_connection* conn);

 private:
  void publisher();
  void broadcast(const std::string& text);
  void send_to(mg_connection* conn, const std::string& text);
  nlohmann::json run_json() const;

  ConsoleConfig cfg_;
  DataSource& source_;
  ShmSource& local_;
  RunController& runs_;
  OperatorMailbox& mailbox_;
  mg_context* ctx_ = nullptr;
  int port_ = 0;

  std::mutex clients_m_;  // the WebSocket clients and every write to them
  std::set<mg_connection*> clients_;

  mutable std::mutex control_m_;  // the run controller, the mailbox, the e-stop state
  bool estop_latched_ = false;    // as the console last commanded it
  std::string last_operator_;  // "estop #3 at …"

  mutable std::mutex state_m_;  // last_status_, events_
  std::string last_status_;
  std::deque<nlohmann::json> events_;

  // Publisher thread only: the run and operator state as last seen, the e-stop's hold of the
  // driver-input ring.
  nlohmann::json last_run_;
  nlohmann::json last_operator_json_ = nlohmann::json::object();

  std::atomic<bool> stop_{false};
  std::thread publisher_;
};

}  // namespace drivesim::console
