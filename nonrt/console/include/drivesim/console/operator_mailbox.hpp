#pragma once
// The writer side of /drivesim.<instance>.operator (shm/include/drivesim/shm/operator.hpp): the
// console creates the segment at start, is its one writer, and closes and removes it at exit.

#include <cstdint>
#include <string>

#include "drivesim/shm/operator.hpp"

namespace drivesim::console {

class OperatorMailbox {
 public:
  // Throws shm::SegmentError (kInUse when another live console holds this instance's mailbox).
  explicit OperatorMailbox(const std::string& instance);
  ~OperatorMailbox();
  OperatorMailbox(const OperatorMailbox&) = delete;
  OperatorMailbox& operator=(const OperatorMailbox&) = delete;

  // Publishes a command and returns its seq. Two commands are kept at least kMinGapNs apart
  // (it sleeps the rest), so a reader polling at 1 kHz, or even at 10 Hz, sees each one.
  std::uint64_t send(shm::OperatorCommandKind kind, shm::OperatorSource source);
  void heartbeat() noexcept { seg_.bump_heartbeat(); }
  const std::string& name() const noexcept { return seg_.name(); }
  std::uint64_t last_seq() const noexcept { return seq_; }

  static constexpr std::int64_t kMinGapNs = 100'000'000;

 private:
  shm::Segment seg_;
  std::uint64_t seq_ = 0;
  std::int64_t last_ns_ = 0;
};

}  // namespace drivesim::console
