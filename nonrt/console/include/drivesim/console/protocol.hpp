#pragma once
// The console's rules, as pure functions the tests call directly: the listen address and the
// token rule, the command messages (validated with messages that name the field and the rule),
// and the JSON the console sends.
//
// Messages (JSON objects, over the WebSocket /ws or POST /api/command):
//   {"cmd": "start", "scenario": "demo.toml", "participant": "P07", "notes": "…", "token": "…"}
//   {"cmd": "stop" | "estop" | "safe_home" | "resume" | "clear", "token": "…"}
// "id" (a number or string) may be added; the reply carries it back.

#include <nlohmann/json.hpp>
#include <optional>
#include <stdexcept>
#include <string>
#include <string_view>
#include <vector>

#include "drivesim/console/data_source.hpp"

namespace drivesim::console {

struct ListenAddress {
  std::string host;  // as given: 127.0.0.1, ::1, localhost, 0.0.0.0, …
  int port = 0;      // 0: any free port (tests)
  bool loopback = false;
  std::string civetweb_ports() const;  // civetweb's listening_ports value
};

// "ADDR:PORT" or "[V6]:PORT"; throws std::invalid_argument naming the rule broken.
ListenAddress parse_listen(const std::string& spec);
bool is_loopback_host(const std::string& host);

// --token FILE|VALUE: the first line of FILE when such a file exists, else VALUE itself; at least
// 12 characters, no spaces or control characters. Throws std::invalid_argument.
std::string resolve_token(const std::string& arg);

// The token rule: a listen address beyond loopback needs a token (throws std::invalid_argument
// saying so); on loopback a token is optional, and when one is given, controls need it too.
void check_token_rule(const ListenAddress& listen, const std::optional<std::string>& token);

// True when no token is required, or `given` equals it (compared in constant time).
bool token_ok(const std::optional<std::string>& required, const std::string& given);

enum class CommandKind { kStart, kStop, kEstop, kSafeHome, kResume, kClear };
const char* to_string(CommandKind k);

struct Command {
  CommandKind kind = CommandKind::kStop;
  std::string scenario;     // start: a file name in the scenarios folder ("demo.toml")
  std::string participant;  // start: participant code, 1–64 printable characters
  std::string notes;        // start: session notes, up to 4000 characters
  std::string token;        // as given ("" when none)
  nlohmann::json id;        // echoed in the reply (null when none)
};

// Parses and validates one command message; throws std::invalid_argument with a message that
// names the field and the rule ("field 'participant': required to start a run").
Command parse_command(std::string_view text);

// The JSON the console sends.
nlohmann::json to_json(const ProcessStatus& p);
nlohmann::json to_json(const PlotSample& s);
nlohmann::json to_json(const HistogramSnapshot& h);

}  // namespace drivesim::console
