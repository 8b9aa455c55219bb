// The IDL topics against the shm messages they mirror (same fields, order, types and units),
// the generated types being fixed-size (what iceoryx needs), RouDi's pools fitting every topic,
// the shipped configurations, and the bridge's pure conversions.

#include <gtest/gtest.h>

#include <cstddef>
#include <fstream>
#include <map>
#include <regex>
#include <sstream>
#include <string>
#include <vector>

#include "dds/ddsi/ddsi_shm_transport.h"
#include "drivesim/bridge/bridge.hpp"
#include "drivesim/dds/dds.hpp"
#include "drivesim/motion/supervisor.hpp"
#include "drivesim/shm/messages.hpp"
#include "iceoryx_posh/mepoo/chunk_header.hpp"
#include "iceoryx_posh/mepoo/chunk_settings.hpp"

namespace {

namespace fs = std::filesystem;
const std::string kSrc = DRIVESIM_SOURCE_DIR;

std::string slurp(const fs::path& p) {
  std::ifstream f(p);
  std::stringstream s;
  s << f.rdbuf();
  return s.str();
}

struct Field {
  std::string type, name, array, unit;  // unit: the last [...] of the field's comment
  int line = 0;
};
using Structs = std::map<std::string, std::vector<Field>>;

// Fields of every `struct NAME {` … `};` in a C++ header or an IDL file: one declaration per line,
// its unit from the comment on that line, else from the comment block right above it.
Structs parse_structs(const std::string& text) {
  Structs out;
  static const std::regex open_re(R"(^\s*struct\s+(?:alignas\(\d+\)\s+)?(\w+)\s*\{)");
  static const std::regex field_re(R"(^\s*([A-Za-z_][\w:]*)\s+(\w+)\s*(\[\d+\])?\s*;\s*(//.*)?$)");
  static const std::regex unit_re(R"(\[([^\]]*)\])");
  std::istringstream in(text);
  std::string line, current, pending;
  int n = 0;
  bool continues = false;        // the previous line was a field with a trailing comment
  std::size_t field_indent = 0;  // where that field's declaration starts
  auto last_unit = [](const std::string& s) {
    std::string u;
    for (auto it = std::sregex_iterator(s.begin(), s.end(), unit_re); it != std::sregex_iterator();
         ++it) {
      u = (*it)[1];
    }
    return u;
  };
  while (std::getline(in, line)) {
    ++n;
    std::smatch m;
    if (current.empty()) {
      if (std::regex_search(line, m, open_re)) {
        current = m[1];
        out[current];
        pending.clear();
      }
      continue;
    }
    if (line.find("};") != std::string::npos) {
      current.clear();
      continue;
    }
    const auto first = line.find_first_not_of(" \t");
    if (first != std::string::npos && line.compare(first, 2, "//") == 0) {
      // Indented past the previous field's start: that field's comment goes on; otherwise a
      // block that belongs to the next field.
      auto& fields = out[current];
      if (!fields.empty() && continues && first > field_indent) {
        if (const std::string u = last_unit(line); !u.empty()) fields.back().unit = u;
      } else {
        pending += line;
        continues = false;
      }
      continue;
    }
    continues = false;
    if (std::regex_match(line, m, field_re)) {
      Field f{m[1], m[2], m[3], last_unit(m[4].str()), n};
      if (f.unit.empty()) f.unit = last_unit(pending);
      out[current].push_back(f);
      continues = m[4].matched;
      field_indent = line.find_first_not_of(" \t");
    }
    pending.clear();
  }
  return out;
}

std::string idl_type_of(const std::string& cpp) {
  static const std::map<std::string, std::string> kMap = {
      {"std::uint64_t", "uint64"},      {"std::int64_t", "int64"},
      {"std::uint32_t", "uint32"},      {"std::int32_t", "int32"},
      {"std::uint8_t", "uint8"},        {"double", "double"},
      {"GearSelector", "int32"},  // an IDL enum is 32 bits too, but int32 keeps the C type
      {"VehicleState", "VehicleState"}, {"MotionState", "MotionState"},
      {"DriverInput", "DriverInput"},   {"TickTiming", "TickTiming"}};
  const auto it = kMap.find(cpp);
  return it == kMap.end() ? "?" + cpp : it->second;
}

struct Pair {
  const char* shm;
  const char* idl;
  friend std::ostream& operator<<(std::ostream& o, const Pair& p) {
    return o << p.shm << " ~ " << p.idl;
  }
};
class IdlMirror : public ::testing::TestWithParam<Pair> {};

TEST_P(IdlMirror, SameFieldsTypesAndUnitsAsTheShmMessage) {
  const char* shm_name = GetParam().shm;
  const char* idl_name = GetParam().idl;
  const Structs shm = parse_structs(slurp(kSrc + "/shm/include/drivesim/shm/messages.hpp"));
  const Structs idl = parse_structs(slurp(kSrc + "/shm/dds/idl/drivesim_topics.idl"));
  ASSERT_TRUE(shm.count(shm_name)) << "messages.hpp has no struct " << shm_name;
  ASSERT_TRUE(idl.count(idl_name)) << "drivesim_topics.idl has no struct " << idl_name;
  const auto& a = shm.at(shm_name);
  const auto& b = idl.at(idl_name);
  ASSERT_FALSE(a.empty());
  ASSERT_EQ(a.size(), b.size()) << shm_name << " has " << a.size() << " fields, the IDL's "
                                << idl_name << " " << b.size();
  for (std::size_t i = 0; i < a.size(); ++i) {
    SCOPED_TRACE(std::string(shm_name) + "." + a[i].name +
                 " (messages.hpp:" + std::to_string(a[i].line) +
                 ", drivesim_topics.idl:" + std::to_string(b[i].line) + ")");
    EXPECT_EQ(a[i].name, b[i].name);
    EXPECT_EQ(idl_type_of(a[i].type), b[i].type);
    EXPECT_EQ(a[i].array, b[i].array);
    EXPECT_EQ(a[i].unit, b[i].unit);
  }
}

INSTANTIATE_TEST_SUITE_P(Messages, IdlMirror,
                         ::testing::Values(Pair{"DriverInput", "DriverInput"},
                                           Pair{"VehicleState", "VehicleState"},
                                           Pair{"MotionState", "MotionState"},
                                           Pair{"TickTiming", "TickTiming"},
                                           Pair{"TelemetrySample", "Telemetry"}),
                         [](const auto& param_info) { return std::string(param_info.param.idl); });

// The parser itself: a unit that differs is caught (the comparison above can fail).
TEST(IdlMirrorParser, ReadsUnitsFromTheLineOrTheCommentAbove) {
  const Structs s = parse_structs(
      "struct A {\n  double x_m;  // along x [m]\n  // felt at the head [m/s²]\n  double f;\n"
      "  uint8 b[6];  // none\n  int64 t;  // a comment that\n           // goes on [ns]\n};\n");
  ASSERT_EQ(s.at("A").size(), 4u);
  EXPECT_EQ(s.at("A")[3].unit, "ns");
  EXPECT_EQ(s.at("A")[0].unit, "m");
  EXPECT_EQ(s.at("A")[1].unit, "m/s²");
  EXPECT_EQ(s.at("A")[2].array, "[6]");
  EXPECT_EQ(s.at("A")[2].unit, "");
}

// Same layout as well, so the bridge copies a mirrored message whole.
#define SAME_OFFSET(S, D, f) EXPECT_EQ(offsetof(drivesim::shm::S, f), offsetof(D, f)) << #S "." #f
TEST(IdlMirror, SameLayout) {
  EXPECT_EQ(sizeof(drivesim::shm::DriverInput), sizeof(drivesim_dds_DriverInput));
  EXPECT_EQ(sizeof(drivesim::shm::VehicleState), sizeof(drivesim_dds_VehicleState));
  EXPECT_EQ(sizeof(drivesim::shm::MotionState), sizeof(drivesim_dds_MotionState));
  EXPECT_EQ(sizeof(drivesim::shm::TickTiming), sizeof(drivesim_dds_TickTiming));
  EXPECT_EQ(sizeof(drivesim::shm::TelemetrySample), sizeof(drivesim_dds_Telemetry));
  SAME_OFFSET(DriverInput, drivesim_dds_DriverInput, gear);
  SAME_OFFSET(DriverInput, drivesim_dds_DriverInput, flags);
  SAME_OFFSET(VehicleState, drivesim_dds_VehicleState, head_fx_mps2);
  SAME_OFFSET(VehicleState, drivesim_dds_VehicleState, slip_angle_max_rad);
  SAME_OFFSET(VehicleState, drivesim_dds_VehicleState, status);
  SAME_OFFSET(VehicleState, drivesim_dds_VehicleState, gear);
  SAME_OFFSET(MotionState, drivesim_dds_MotionState, valve_cmd);
  SAME_OFFSET(MotionState, drivesim_dds_MotionState, supervisor_state);
  SAME_OFFSET(MotionState, drivesim_dds_MotionState, active_faults);
  SAME_OFFSET(MotionState, drivesim_dds_MotionState, reserved1);
  SAME_OFFSET(TickTiming, drivesim_dds_TickTiming, overruns);
  SAME_OFFSET(TelemetrySample, drivesim_dds_Telemetry, motion);
  SAME_OFFSET(TelemetrySample, drivesim_dds_Telemetry, input);
  SAME_OFFSET(TelemetrySample, drivesim_dds_Telemetry, timing);
}
#undef SAME_OFFSET

// iceoryx carries only fixed-size types; idlc marks them.
TEST(IdlTopics, EveryTopicTypeIsFixedSize) {
  for (const dds_topic_descriptor_t* d :
       {drivesim::dds::Topic<drivesim_dds_Telemetry>::descriptor(),
        drivesim::dds::Topic<drivesim_dds_VehicleState>::descriptor(),
        drivesim::dds::Topic<drivesim_dds_MotionState>::descriptor(),
        drivesim::dds::Topic<drivesim_dds_ActuatorState>::descriptor(),
        drivesim::dds::Topic<drivesim_dds_RigStatus>::descriptor(),
        drivesim::dds::Topic<drivesim_dds_LatencyStats>::descriptor(),
        drivesim::dds::Topic<drivesim_dds_ExperimentEvent>::descriptor()}) {
    EXPECT_TRUE(d->m_flagset & DDS_TOPIC_FIXED_SIZE) << d->m_typename;
  }
}

// Every topic's chunk (iceoryx's ChunkHeader + Cyclone's iceoryx_header_t + the sample, as
// iceoryx itself computes it) fits one of RouDi's pools in config/iceoryx/roudi.toml.
TEST(RoudiConfig, EveryTopicFitsAPool) {
  const std::string toml = slurp(kSrc + "/config/iceoryx/roudi.toml");
  static const std::regex size_re(R"(\n\s*size\s*=\s*(\d+))");
  std::vector<std::uint32_t> pools;
  for (auto it = std::sregex_iterator(toml.begin(), toml.end(), size_re);
       it != std::sregex_iterator(); ++it) {
    pools.push_back(static_cast<std::uint32_t>(std::stoul((*it)[1])));
  }
  ASSERT_EQ(pools.size(), 3u) << toml;
  const std::pair<const char*, std::uint32_t> topics[] = {
      {"Telemetry", sizeof(drivesim_dds_Telemetry)},
      {"VehicleState", sizeof(drivesim_dds_VehicleState)},
      {"MotionState", sizeof(drivesim_dds_MotionState)},
      {"ActuatorState", sizeof(drivesim_dds_ActuatorState)},
      {"RigStatus", sizeof(drivesim_dds_RigStatus)},
      {"LatencyStats", sizeof(drivesim_dds_LatencyStats)},
      {"ExperimentEvent", sizeof(drivesim_dds_ExperimentEvent)}};
  for (const auto& [name, size] : topics) {
    auto cs = iox::mepoo::ChunkSettings::create(size, 8, sizeof(iceoryx_header_t), 8);
    ASSERT_FALSE(cs.has_error()) << name;
    const std::uint32_t need = cs.value().requiredChunkSize();
    bool fits = false;
    for (std::uint32_t p : pools) fits |= p + sizeof(iox::mepoo::ChunkHeader) >= need;
    EXPECT_TRUE(fits) << name << " (" << size << " B) needs a " << need << " B chunk";
    std::printf("%-16s sample %4u B, chunk %4u B\n", name, size, need);
  }
}

// ---------------------------------------------------------------------------------------------
// The shipped configurations

TEST(DdsConfig, LoopbackIsLoOnlyWithoutMulticastAndWithSharedMemory) {
  const auto s = drivesim::dds::read_config(kSrc + "/config/dds/loopback.xml");
  EXPECT_TRUE(s.shared_memory);
  EXPECT_EQ(s.uri, "file://" + kSrc + "/config/dds/loopback.xml");
  const std::string x = slurp(s.file);
  EXPECT_NE(x.find("<NetworkInterface name=\"lo\"/>"), std::string::npos);
  EXPECT_NE(x.find("<AllowMulticast>false</AllowMulticast>"), std::string::npos);
  EXPECT_NE(x.find("<Peer address=\"127.0.0.1\"/>"), std::string::npos);
  const auto n = drivesim::dds::read_config(kSrc + "/config/dds/loopback-noshm.xml");
  EXPECT_FALSE(n.shared_memory);
  EXPECT_NE(slurp(n.file).find("<AllowMulticast>false</AllowMulticast>"), std::string::npos);
  const std::string net = slurp(kSrc + "/config/dds/network.example.xml");
  EXPECT_NE(net.find("<AllowMulticast>false</AllowMulticast>"), std::string::npos);
  EXPECT_FALSE(drivesim::dds::read_config(kSrc + "/config/dds/network.example.xml").shared_memory);
}

TEST(DdsConfig, MissingOrForeignFilesAreRefusedByName) {
  try {
    drivesim::dds::read_config("/nonexistent/dds.xml");
    FAIL() << "no error";
  } catch (const drivesim::dds::DdsError& e) {
    EXPECT_NE(std::string(e.what()).find("/nonexistent/dds.xml: cannot read"), std::string::npos)
        << e.what();
    EXPECT_NE(std::string(e.what()).find("never falls back"), std::string::npos) << e.what();
  }
  try {
    drivesim::dds::read_config(kSrc + "/config/iceoryx/roudi.toml");
    FAIL() << "no error";
  } catch (const drivesim::dds::DdsError& e) {
    EXPECT_NE(std::string(e.what()).find("roudi.toml: not a Cyclone DDS configuration"),
              std::string::npos)
        << e.what();
  }
}

TEST(DdsConfig, SharedMemoryInACommentDoesNotCount) {
  const fs::path f = fs::temp_directory_path() / ("dds-cfg-" + std::to_string(::getpid()) + ".xml");
  std::ofstream(f)
      << "<CycloneDDS><Domain><!-- <SharedMemory><Enable>true</Enable></SharedMemory> -->"
         "<SharedMemory><Enable>false</Enable></SharedMemory></Domain></CycloneDDS>";
  EXPECT_FALSE(drivesim::dds::read_config(f).shared_memory);
  fs::remove(f);
}

// ---------------------------------------------------------------------------------------------
// The bridge's pure parts

TEST(Bridge, MirroredMessagesCopyFieldForField) {
  drivesim::shm::TelemetrySample s{};
  s.state.tick = 42;
  s.state.head_fz_mps2 = 9.81;
  s.state.gear = -1;
  s.motion.valve_cmd[5] = -0.25;
  s.motion.active_faults = 0x80;
  s.input.gear = drivesim::shm::GearSelector::kDrive;
  s.timing.compute_ns = 4400;
  const auto t = drivesim::bridge::to_dds(s);
  EXPECT_EQ(t.state.tick, 42u);
  EXPECT_EQ(t.state.head_fz_mps2, 9.81);
  EXPECT_EQ(t.state.gear, -1);
  EXPECT_EQ(t.motion.valve_cmd[5], -0.25);
  EXPECT_EQ(t.motion.active_faults, 0x80u);
  EXPECT_EQ(t.input.gear, 3);
  EXPECT_EQ(t.timing.compute_ns, 4400);
  drivesim::shm::ActuatorFeedback fb{};
  fb.seq = 7;
  fb.force_n[2] = 1234.5;
  const auto a = drivesim::bridge::actuator_state(s, fb);
  EXPECT_EQ(a.tick, 42u);
  EXPECT_EQ(a.valve_cmd[5], -0.25);
  EXPECT_EQ(a.feedback_seq, 7u);
  EXPECT_EQ(a.feedback_force_n[2], 1234.5);
}

TEST(Bridge, GapCounterCountsLostTicks) {
  drivesim::bridge::GapCounter g;
  EXPECT_EQ(g.see(0), 0u);
  EXPECT_EQ(g.see(1), 0u);
  EXPECT_EQ(g.see(5), 3u);
  EXPECT_EQ(g.see(6), 0u);
  EXPECT_EQ(g.see(0), 0u);  // a restarted core: a new sequence, not a loss
  EXPECT_EQ(g.gaps, 1u);
  EXPECT_EQ(g.lost, 3u);
  EXPECT_EQ(g.samples, 5u);
}

TEST(Bridge, EventsFromConsecutiveTicks) {
  using drivesim::motion::FaultCause;
  using drivesim::motion::MotionState;
  drivesim::shm::TelemetrySample a{}, b{};
  a.motion.present = b.motion.present = 1;
  a.motion.supervisor_state = static_cast<std::uint8_t>(MotionState::kRun);
  b = a;
  b.state.tick = 10;
  EXPECT_TRUE(drivesim::bridge::tick_events(&a, b).empty());
  b.motion.supervisor_state = static_cast<std::uint8_t>(MotionState::kFault);
  b.motion.latched_fault = static_cast<std::uint8_t>(FaultCause::kFeedbackLost);
  b.state.status = drivesim::shm::kStateEstop;
  const auto ev = drivesim::bridge::tick_events(&a, b);
  ASSERT_EQ(ev.size(), 3u);
  EXPECT_EQ(ev[0].kind, drivesim_dds_EVENT_SUPERVISOR_STATE);
  EXPECT_EQ(ev[1].kind, drivesim_dds_EVENT_FAULT_LATCHED);
  EXPECT_EQ(ev[1].code, static_cast<std::int64_t>(FaultCause::kFeedbackLost));
  EXPECT_EQ(ev[1].tick, 10u);
  EXPECT_EQ(std::string(ev[1].text), std::string("fault latched: ") +
                                         drivesim::motion::to_string(FaultCause::kFeedbackLost));
  EXPECT_EQ(ev[2].kind, drivesim_dds_EVENT_ESTOP);
  const auto cleared = drivesim::bridge::tick_events(&b, a);
  ASSERT_EQ(cleared.size(), 2u);
  EXPECT_EQ(cleared[1].kind, drivesim_dds_EVENT_FAULT_CLEARED);
}

TEST(Bridge, LatencyFiguresFromAHistogram) {
  drivesim::latency::HistogramSeries s;
  s.bins.assign(100, 0);
  s.bins[3] = 98;  // 3 … 4 µs
  s.bins[50] = 2;  // 50 … 51 µs
  s.count = 100;
  s.min_ns = 3100;
  s.max_ns = 50500;
  s.avg_ns = 4000;
  const auto f = drivesim::bridge::latency_figures(s);
  EXPECT_EQ(f.count, 100u);
  EXPECT_EQ(f.p50_ns, 4000);   // the bin's upper edge
  EXPECT_EQ(f.p99_ns, 50500);  // lowered to the max inside that bin
  EXPECT_EQ(f.max_ns, 50500);
  EXPECT_EQ(f.min_ns, 3100);
  EXPECT_EQ(drivesim::bridge::latency_figures(drivesim::latency::HistogramSeries{}).p99_ns, 0);
}

TEST(Bridge, EventTextIsCutToTheField) {
  const auto e =
      drivesim::bridge::make_event(drivesim_dds_EVENT_CORE_STARTED, 1, 2, 3, std::string(500, 'x'));
  EXPECT_EQ(std::string(e.text).size(), sizeof e.text - 1);
}

}  // namespace
