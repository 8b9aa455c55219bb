#pragma once
// drivesim_dds: a small RAII layer over Cyclone DDS's C API (dds.h) for the topics declared in
// shm/dds/idl/drivesim_topics.idl. Not rt-safe: DDS allocates, locks and makes system calls, so
// only non-real-time processes (the bridge and the peers) use it, never the core's loop thread.
//
// A participant is always made from an explicit configuration file (never Cyclone's built-in
// default, which announces itself by multicast on every interface); the file is also put into
// CYCLONEDDS_URI so that anything else in the process sees the same configuration. With shared
// memory enabled in that file, iox-roudi must run first: Participant checks it and says so
// instead of letting dds_create_participant wait for it forever.

#include <dds/dds.h>
#include <dds/ddsc/dds_loan_api.h>

#include <cstdint>
#include <filesystem>
#include <stdexcept>
#include <string>
#include <vector>

#include "drivesim_topics.h"

namespace drivesim::dds {

class DdsError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

// The shipped default: config/dds/loopback.xml, found by config::find_shipped_file.
std::filesystem::path default_config_file();

// What a configuration file asks for, read before Cyclone sees it. Throws DdsError when the file
// cannot be read or is not a <CycloneDDS> document.
struct ConfigSummary {
  std::filesystem::path file;  // absolute
  std::string uri;             // file://<absolute path>, what CYCLONEDDS_URI is set to
  bool shared_memory = false;  // <SharedMemory><Enable>true</Enable>
};
ConfigSummary read_config(const std::filesystem::path& file);

// True when iox-roudi answers on its socket (/tmp/roudi, iceoryx 2.0); otherwise false with the
// reason in *why.
bool roudi_running(std::string* why);

struct ParticipantOptions {
  std::filesystem::path config;  // Cyclone XML (required)
  std::uint32_t domain = 0;      // DDS domain id (0 … 230 with the default port mapping)
  // dds_create_participant blocks while iox-roudi does not answer; past this the process is
  // ended with a message (a hung participant would otherwise hang its program silently).
  double create_timeout_s = 15;
  std::filesystem::path trace_file;  // non-empty: Cyclone's config+discovery trace goes there
};

class Participant {
 public:
  explicit Participant(const ParticipantOptions& opt);  // throws DdsError
  ~Participant();
  Participant(const Participant&) = delete;
  Participant& operator=(const Participant&) = delete;

  dds_entity_t handle() const noexcept { return participant_; }
  const ConfigSummary& config() const noexcept { return config_; }
  std::uint32_t domain() const noexcept { return domain_; }

 private:
  ConfigSummary config_;
  std::uint32_t domain_ = 0;
  dds_entity_t domain_entity_ = 0;
  dds_entity_t participant_ = 0;
};

// QoS per kind of topic (docs/dds.md). All are volatile, keep-last and reliable: what Cyclone's
// iceoryx path accepts (fixed-size type, volatile, keep-last depth <= 256 for readers, <= 16
// for writers).
enum class QosProfile {
  kStream,  // every core tick: writer 16 deep, reader 256 deep (a quarter second at 1 kHz)
  kStatus,  // newest wins (rig status, latency statistics): writer 1, reader 16 deep
  kEvents,  // experiment events: writer 16, reader 64 deep
};

template <class T>
struct Topic;  // name, type descriptor and QoS of each topic type (specialised below)

#define DRIVESIM_DDS_TOPIC(type, topic_name, profile)                                         \
  template <>                                                                                 \
  struct Topic<drivesim_dds_##type> {                                                         \
    static constexpr const char* kName = topic_name;                                          \
    static constexpr QosProfile kQos = QosProfile::profile;                                   \
    static const dds_topic_descriptor_t* descriptor() { return &drivesim_dds_##type##_desc; } \
  };
DRIVESIM_DDS_TOPIC(Telemetry, "drivesim_Telemetry", kStream)
DRIVESIM_DDS_TOPIC(VehicleState, "drivesim_VehicleState", kStream)
DRIVESIM_DDS_TOPIC(MotionState, "drivesim_MotionState", kStream)
DRIVESIM_DDS_TOPIC(ActuatorState, "drivesim_ActuatorState", kStream)
DRIVESIM_DDS_TOPIC(RigStatus, "drivesim_RigStatus", kStatus)
DRIVESIM_DDS_TOPIC(LatencyStats, "drivesim_LatencyStats", kStatus)
DRIVESIM_DDS_TOPIC(ExperimentEvent, "drivesim_ExperimentEvent", kEvents)
#undef DRIVESIM_DDS_TOPIC

// Untyped parts, shared by every Writer<T> / Reader<T>.
namespace detail {
dds_entity_t make_topic(const Participant& p, const dds_topic_descriptor_t* desc, const char* name);
dds_entity_t make_writer(const Participant& p, dds_entity_t topic, QosProfile q, const char* name);
dds_entity_t make_reader(const Participant& p, dds_entity_t topic, QosProfile q, const char* name);
void check(dds_return_t rc, const std::string& what);  // throws DdsError naming what and why
std::uint32_t matched(dds_entity_t entity, bool writer);
class Handle {  // owns one DDS entity
 public:
  Handle() = default;
  explicit Handle(dds_entity_t h) : h_(h) {}
  ~Handle();
  Handle(Handle&& o) noexcept : h_(o.h_) { o.h_ = 0; }
  Handle& operator=(Handle&& o) noexcept;
  Handle(const Handle&) = delete;
  Handle& operator=(const Handle&) = delete;
  dds_entity_t get() const noexcept { return h_; }

 private:
  dds_entity_t h_ = 0;
};
}  // namespace detail

template <class T>
class Writer {
 public:
  explicit Writer(const Participant& p)
      : topic_(detail::make_topic(p, Topic<T>::descriptor(), Topic<T>::kName)),
        writer_(detail::make_writer(p, topic_.get(), Topic<T>::kQos, Topic<T>::kName)) {}

  // Publishes one sample, stamped with the current time (dds_time(), CLOCK_REALTIME).
  void write(const T& sample) {
    detail::check(dds_write(writer_.get(), &sample), std::string("write ") + Topic<T>::kName);
  }
  // Readers that match this writer now (discovery takes a moment after both exist).
  std::uint32_t matched_readers() const { return detail::matched(writer_.get(), true); }
  // True when Cyclone will hand this writer's samples to local readers through iceoryx.
  bool shared_memory() const { return dds_is_shared_memory_available(writer_.get()); }
  dds_entity_t handle() const noexcept { return writer_.get(); }

 private:
  detail::Handle topic_;
  detail::Handle writer_;
};

template <class T>
struct Received {
  T value;
  dds_time_t source_time_ns;     // the writer's dds_time() when it wrote [ns, CLOCK_REALTIME]
  dds_time_t reception_time_ns;  // dds_time() when this process took it [ns, CLOCK_REALTIME]
};

template <class T>
class Reader {
 public:
  explicit Reader(const Participant& p)
      : topic_(detail::make_topic(p, Topic<T>::descriptor(), Topic<T>::kName)),
        reader_(detail::make_reader(p, topic_.get(), Topic<T>::kQos, Topic<T>::kName)),
        waitset_(dds_create_waitset(p.handle())) {
    detail::check(waitset_.get(), "create waitset");
    const dds_entity_t cond = dds_create_readcondition(reader_.get(), DDS_ANY_STATE);
    detail::check(cond, std::string("create read condition on ") + Topic<T>::kName);
    condition_ = detail::Handle(cond);
    detail::check(dds_waitset_attach(waitset_.get(), condition_.get(), 0), "attach waitset");
  }

  // Waits up to timeout_ns for data, then appends everything available (oldest first) to out.
  // Returns the number appended (0 on timeout).
  std::size_t take(std::vector<Received<T>>& out, dds_duration_t timeout_ns) {
    detail::check(dds_waitset_wait(waitset_.get(), nullptr, 0, timeout_ns),
                  std::string("wait on ") + Topic<T>::kName);
    constexpr int kBatch = 64;
    T buf[kBatch];
    void* ptrs[kBatch];
    dds_sample_info_t info[kBatch];
    for (int i = 0; i < kBatch; ++i) ptrs[i] = &buf[i];
    std::size_t n = 0;
    for (;;) {
      const dds_return_t got = dds_take(reader_.get(), ptrs, info, kBatch, kBatch);
      detail::check(got, std::string("take ") + Topic<T>::kName);
      const dds_time_t now = dds_time();
      for (int i = 0; i < got; ++i) {
        if (!info[i].valid_data) continue;
        out.push_back(Received<T>{buf[i], info[i].source_timestamp, now});
        ++n;
      }
      if (got < kBatch) break;
    }
    return n;
  }
  std::uint32_t matched_writers() const { return detail::matched(reader_.get(), false); }
  bool shared_memory() const { return dds_is_shared_memory_available(reader_.get()); }
  dds_entity_t handle() const noexcept { return reader_.get(); }

 private:
  detail::Handle topic_;
  detail::Handle reader_;
  detail::Handle waitset_;
  detail::Handle condition_;
};

// Mirrors between the shm messages and the DDS types (same layout; see idl_mirror_test).
const char* event_kind_name(drivesim_dds_EventKind k) noexcept;

}  // namespace drivesim::dds
