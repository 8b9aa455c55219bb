#include "drivesim/console/operator_mailbox.hpp"

#include <unistd.h>

#include <ctime>

namespace drivesim::console {

namespace {
std::int64_t mono_ns() {
  timespec ts{};
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return static_cast<std::int64_t>(ts.tv_sec) * 1000000000LL + ts.tv_nsec;
}
}  // namespace

OperatorMailbox::OperatorMailbox(const std::string& instance)
    : seg_(shm::Segment::create(shm::operator_segment_name(instance), shm::kOperatorMagic,
                                shm::kOperatorLayoutVersion, sizeof(shm::OperatorSegment))) {
  seg_.as<shm::OperatorSegment>().command.init();
  seg_.mark_ready();
}

OperatorMailbox::~OperatorMailbox() {
  seg_.mark_closed();
  shm::Segment::unlink(seg_.name());
}

std::uint64_t OperatorMailbox::send(shm::OperatorCommandKind kind, shm::OperatorSource source) {
  const std::int64_t wait = last_ns_ + kMinGapNs - mono_ns();
  if (last_ns_ != 0 && wait > 0) {
    timespec ts{wait / 1000000000LL, wait % 1000000000LL};
    nanosleep(&ts, nullptr);
  }
  shm::OperatorCommand c{};
  c.seq = ++seq_;
  c.time_ns = mono_ns();
  c.kind = kind;
  c.source = source;
  c.source_pid = static_cast<std::int32_t>(::getpid());
  seg_.as<shm::OperatorSegment>().command.store(c);
  last_ns_ = c.time_ns;
  return c.seq;
}

}  // namespace drivesim::console
