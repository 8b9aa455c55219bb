#pragma once
// The reading side of the operator's mailbox (operator.hpp) for a process with a real-time loop
// (drivesim-core, drivesim-daq): the console is optional and may start, stop and restart at any
// time, so a non-real-time thread keeps the newest console's segment mapped and the loop polls
// whatever is mapped.
//
//   OperatorLink    non-RT: refresh() now and then (the core does it every 200 ms) opens the
//                   segment when a console appears and switches to a new one when the old
//                   console is gone. Mappings the loop may still read are never unmapped while
//                   the link lives (at most kMaxMappings; a console restarted more often than that
//                   is no longer followed, and refresh() says so once).
//   OperatorPoller  RT: poll() once per tick. Bounded, no lock, no allocation, no system call.
//                   Commands given before `not_before_ns` (the process's start) are ignored: the
//                   mailbox of a console that outlives a run still holds that run's last command,
//                   and a new core must not start e-stopped by it. A new console's first command
//                   is read even if it was given before the poller saw the segment.

#include <atomic>
#include <cstddef>
#include <cstdint>
#include <string>
#include <utility>
#include <vector>

#include "drivesim/shm/operator.hpp"
#include "drivesim/shm/segment.hpp"

namespace drivesim::shm {

class OperatorLink {
 public:
  static constexpr std::size_t kMaxMappings = 32;

  explicit OperatorLink(const std::string& instance) : name_(operator_segment_name(instance)) {
    maps_.reserve(kMaxMappings);  // never reallocated: current() points into these mappings
  }
  OperatorLink(const OperatorLink&) = delete;
  OperatorLink& operator=(const OperatorLink&) = delete;

  // Non-RT. Returns true when it switched to a (new) console's segment.
  bool refresh() {
    const OperatorSegment* cur = cur_.load(std::memory_order_acquire);
    if (cur != nullptr && !maps_.empty()) {
      const Segment& m = maps_.back();
      if (m.state() == SegmentState::kReady && m.writer_alive()) return false;  // still live
    }
    if (maps_.size() >= kMaxMappings) {
      exhausted_ = true;
      return false;
    }
    try {
      Segment s = Segment::open(name_, kOperatorMagic, kOperatorLayoutVersion,
                                sizeof(OperatorSegment), Segment::Access::kReadOnly);
      if (!maps_.empty()) {
        const SegmentHeader& a = maps_.back().header();
        const SegmentHeader& b = s.header();
        if (a.writer_pid == b.writer_pid && a.creation_time_ns == b.creation_time_ns)
          return false;  // the same (dead) console's segment: nothing new to follow
      }
      if (!s.writer_alive()) return false;
      maps_.push_back(std::move(s));
      cur_.store(&maps_.back().as<OperatorSegment>(), std::memory_order_release);
      generation_.fetch_add(1, std::memory_order_release);
      return true;
    } catch (const SegmentError&) {
      return false;  // no console (yet): the mailbox is optional
    }
  }

  // RT: the newest console's segment, or null; generation() counts the switches.
  const OperatorSegment* current() const noexcept { return cur_.load(std::memory_order_acquire); }
  std::uint64_t generation() const noexcept { return generation_.load(std::memory_order_acquire); }
  bool exhausted() const noexcept { return exhausted_; }
  const std::string& name() const noexcept { return name_; }

 private:
  std::string name_;
  std::vector<Segment> maps_;
  std::atomic<const OperatorSegment*> cur_{nullptr};
  std::atomic<std::uint64_t> generation_{0};
  bool exhausted_ = false;
};

class OperatorPoller {
 public:
  explicit OperatorPoller(std::int64_t not_before_ns) noexcept : not_before_ns_(not_before_ns) {}

  // RT, once per tick: true with the command in `out` once per new command.
  bool poll(const OperatorLink& link, OperatorCommand& out) noexcept {
    // One atomic load; a mapping is never unmapped while the link lives, so a new address is a
    // new console, whose sequence counts from 1 again.
    const OperatorSegment* seg = link.current();
    if (seg != seg_) {
      seg_ = seg;
      reader_ = OperatorMailboxReader{};
    }
    if (seg == nullptr) return false;
    OperatorCommand c;
    if (!reader_.poll(*seg, c)) return false;
    if (c.time_ns < not_before_ns_) return false;  // given before this process started
    out = c;
    return true;
  }

 private:
  std::int64_t not_before_ns_;
  const OperatorSegment* seg_ = nullptr;
  OperatorMailboxReader reader_;
};

}  // namespace drivesim::shm
