// Reading a Cyclone configuration file before Cyclone does, and probing iox-roudi.

#include <sys/socket.h>
#include <sys/un.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <fstream>
#include <regex>
#include <sstream>

#include "drivesim/config/rig.hpp"
#include "drivesim/dds/dds.hpp"

namespace drivesim::dds {

namespace fs = std::filesystem;

fs::path default_config_file() { return config::find_shipped_file("config/dds/loopback.xml"); }

namespace {
std::string strip_comments(std::string xml) {
  for (std::size_t b; (b = xml.find("<!--")) != std::string::npos;) {
    const std::size_t e = xml.find("-->", b + 4);
    xml.erase(b, e == std::string::npos ? std::string::npos : e + 3 - b);
  }
  return xml;
}
}  // namespace

ConfigSummary read_config(const fs::path& file) {
  std::error_code ec;
  const fs::path abs = fs::absolute(file, ec);
  std::ifstream in(abs);
  if (!in) {
    throw DdsError(file.string() + ": cannot read the DDS configuration (" + std::strerror(errno) +
                   "); drivesim never falls back to Cyclone's default configuration");
  }
  std::stringstream ss;
  ss << in.rdbuf();
  const std::string xml = strip_comments(ss.str());
  if (xml.find("<CycloneDDS") == std::string::npos) {
    throw DdsError(abs.string() + ": not a Cyclone DDS configuration (no <CycloneDDS> element)");
  }
  ConfigSummary s;
  s.file = abs;
  s.uri = "file://" + abs.string();
  // Cyclone's own parser is the judge of the rest; here only what decides whether iox-roudi is
  // needed: <SharedMemory> ... <Enable>true</Enable> ... </SharedMemory>.
  static const std::regex shm_re(
      R"(<SharedMemory\b[^>]*>[\s\S]*?<Enable>\s*(true|false)\s*</Enable>[\s\S]*?</SharedMemory>)",
      std::regex::icase);
  std::smatch m;
  if (std::regex_search(xml, m, shm_re)) s.shared_memory = (m[1] == "true" || m[1] == "TRUE");
  return s;
}

bool roudi_running(std::string* why) {
  // iceoryx 2.0's RouDi receives its clients on the datagram socket /tmp/roudi. connect() to a
  // datagram socket only succeeds while a process has it bound; a stale file gives ECONNREFUSED.
  constexpr const char* kPath = "/tmp/roudi";
  const int fd = ::socket(AF_UNIX, SOCK_DGRAM | SOCK_CLOEXEC, 0);
  if (fd < 0) {
    if (why) *why = std::string("socket(AF_UNIX): ") + std::strerror(errno);
    return false;
  }
  sockaddr_un addr{};
  addr.sun_family = AF_UNIX;
  std::strncpy(addr.sun_path, kPath, sizeof addr.sun_path - 1);
  const int rc = ::connect(fd, reinterpret_cast<const sockaddr*>(&addr), sizeof addr);
  const int err = errno;
  ::close(fd);
  if (rc == 0) return true;
  if (why) {
    *why = std::string("iox-roudi is not running (") + kPath + ": " + std::strerror(err) +
           "); start it first: iox-roudi -c config/iceoryx/roudi.toml";
  }
  return false;
}

const char* event_kind_name(drivesim_dds_EventKind k) noexcept {
  switch (k) {
    case drivesim_dds_EVENT_CORE_STARTED:
      return "core-started";
    case drivesim_dds_EVENT_CORE_STOPPED:
      return "core-stopped";
    case drivesim_dds_EVENT_CORE_LOST:
      return "core-lost";
    case drivesim_dds_EVENT_FAULT_LATCHED:
      return "fault-latched";
    case drivesim_dds_EVENT_FAULT_CLEARED:
      return "fault-cleared";
    case drivesim_dds_EVENT_SUPERVISOR_STATE:
      return "supervisor-state";
    case drivesim_dds_EVENT_ESTOP:
      return "estop";
    case drivesim_dds_EVENT_TELEMETRY_GAP:
      return "telemetry-gap";
  }
  return "unknown";
}

}  // namespace drivesim::dds
