// Participant, topics, writers and readers over Cyclone DDS's C API.

#include <chrono>
#include <condition_variable>
#include <cstdlib>
#include <iostream>
#include <mutex>
#include <thread>

#include "drivesim/dds/dds.hpp"

namespace drivesim::dds {

namespace detail {

void check(dds_return_t rc, const std::string& what) {
  if (rc < 0) throw DdsError("DDS: " + what + " failed: " + dds_strretcode(rc));
}

Handle::~Handle() {
  if (h_ > 0) dds_delete(h_);  // an entity already deleted with its parent just returns an error
}

Handle& Handle::operator=(Handle&& o) noexcept {
  if (this != &o) {
    if (h_ > 0) dds_delete(h_);
    h_ = o.h_;
    o.h_ = 0;
  }
  return *this;
}

dds_entity_t make_topic(const Participant& p, const dds_topic_descriptor_t* desc,
                        const char* name) {
  const dds_entity_t t = dds_create_topic(p.handle(), desc, name, nullptr, nullptr);
  check(t, std::string("create topic ") + name);
  return t;
}

namespace {
struct Qos {
  dds_qos_t* q = dds_create_qos();
  ~Qos() { dds_delete_qos(q); }
};

void set_qos(dds_qos_t* q, QosProfile profile, bool writer) {
  // Volatile + keep-last + reliable everywhere: iceoryx carries it, and a slow reader loses the
  // oldest samples (it sees the gap in the tick numbers) instead of blocking the bridge.
  dds_qset_durability(q, DDS_DURABILITY_VOLATILE);
  dds_qset_reliability(q, DDS_RELIABILITY_RELIABLE, DDS_MSECS(10));
  dds_qset_liveliness(q, DDS_LIVELINESS_AUTOMATIC, DDS_INFINITY);
  int depth = 1;
  switch (profile) {
    case QosProfile::kStream:
      depth = writer ? 16 : 256;
      break;
    case QosProfile::kStatus:
      depth = writer ? 1 : 16;
      break;
    case QosProfile::kEvents:
      depth = writer ? 16 : 64;
      break;
  }
  dds_qset_history(q, DDS_HISTORY_KEEP_LAST, depth);
}
}  // namespace

dds_entity_t make_writer(const Participant& p, dds_entity_t topic, QosProfile profile,
                         const char* name) {
  Qos qos;
  set_qos(qos.q, profile, true);
  const dds_entity_t w = dds_create_writer(p.handle(), topic, qos.q, nullptr);
  check(w, std::string("create writer for ") + name);
  return w;
}

dds_entity_t make_reader(const Participant& p, dds_entity_t topic, QosProfile profile,
                         const char* name) {
  Qos qos;
  set_qos(qos.q, profile, false);
  const dds_entity_t r = dds_create_reader(p.handle(), topic, qos.q, nullptr);
  check(r, std::string("create reader for ") + name);
  return r;
}

std::uint32_t matched(dds_entity_t entity, bool writer) {
  if (writer) {
    dds_publication_matched_status_t st{};
    check(dds_get_publication_matched_status(entity, &st), "publication matched status");
    return st.current_count;
  }
  dds_subscription_matched_status_t st{};
  check(dds_get_subscription_matched_status(entity, &st), "subscription matched status");
  return st.current_count;
}

}  // namespace detail

namespace {
// Ends the process if creating the domain hangs (iox-roudi gone between the probe and the
// call, or not answering): a program that hangs silently is worse than one that says why.
class CreateWatchdog {
 public:
  CreateWatchdog(double timeout_s, std::string what) : what_(std::move(what)) {
    thread_ = std::thread([this, timeout_s] {
      std::unique_lock lock(mu_);
      if (!cv_.wait_for(lock, std::chrono::duration<double>(timeout_s), [this] { return done_; })) {
        std::cerr << "drivesim dds: " << what_ << " did not return within " << timeout_s
                  << " s; with shared memory enabled this means iox-roudi is not answering "
                     "(is it running, with the same iceoryx version?)\n";
        std::_Exit(3);
      }
    });
  }
  ~CreateWatchdog() {
    {
      std::lock_guard lock(mu_);
      done_ = true;
    }
    cv_.notify_all();
    thread_.join();
  }

 private:
  std::string what_;
  std::mutex mu_;
  std::condition_variable cv_;
  bool done_ = false;
  std::thread thread_;
};
}  // namespace

Participant::Participant(const ParticipantOptions& opt)
    : config_(read_config(opt.config)), domain_(opt.domain) {
  if (opt.domain > 230) {
    throw DdsError("DDS domain " + std::to_string(opt.domain) +
                   " is out of range (0 … 230 with the standard port mapping)");
  }
  if (config_.shared_memory) {
    std::string why;
    if (!roudi_running(&why)) {
      throw DdsError(config_.file.string() + " enables shared memory, but " + why);
    }
  }
  // The URI is a list: the file, then (when asked) a tracing fragment.
  std::string uri = config_.uri;
  if (!opt.trace_file.empty()) {
    uri += ",<Tracing><Category>config,discovery</Category><OutputFile>" +
           std::filesystem::absolute(opt.trace_file).string() + "</OutputFile></Tracing>";
  }
  // Anything else in this process that reads CYCLONEDDS_URI sees the same configuration.
  ::setenv("CYCLONEDDS_URI", uri.c_str(), 1);
  {
    CreateWatchdog guard(opt.create_timeout_s,
                         "creating the DDS domain from " + config_.file.string());
    domain_entity_ = dds_create_domain(opt.domain, uri.c_str());
    if (domain_entity_ < 0) {
      throw DdsError(config_.file.string() + ": Cyclone DDS refused the configuration (" +
                     dds_strretcode(domain_entity_) + "; its message above names the element)");
    }
    participant_ = dds_create_participant(opt.domain, nullptr, nullptr);
  }
  if (participant_ < 0) {
    const dds_return_t rc = participant_;
    dds_delete(domain_entity_);
    throw DdsError("DDS: create participant in domain " + std::to_string(opt.domain) + " with " +
                   config_.file.string() + " failed: " + dds_strretcode(rc));
  }
}

Participant::~Participant() {
  if (participant_ > 0) dds_delete(participant_);
  if (domain_entity_ > 0) dds_delete(domain_entity_);
}

}  // namespace drivesim::dds
