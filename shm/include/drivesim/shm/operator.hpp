#pragma once
// The operator's mailbox: commands from the experiment console (e-stop, safe home, resume,
// clear) to the real-time core and the servo-DAQ bridge, in its own small segment
// `/drivesim.<instance>.operator` that drivesim-console creates and is the one writer of.
//
// One SeqlockSlot holds the newest command: newest wins, as for a button. Every command carries
// a sequence number from 1 that the console increments per command, so a reader acts on each
// command once (seq greater than the last one it acted on) and may miss an intermediate one
// only if two arrive within one of its polls; the console therefore never sends two commands
// closer than its own status period (100 ms), and an e-stop stays latched in the core until a
// later resume or clear says otherwise.
//
// Readers (core, DAQ): Segment::open() it off the real-time path (at configure time, or from a
// non-real-time thread that retries while the console is not running), then call
// OperatorMailboxReader::poll() once per tick: a bounded seqlock read of 40 bytes, no lock, no
// allocation, no system call. The console bumps the header's heartbeat at 10 Hz, so a reader can
// tell a live console from a dead one (writer_alive() or a frozen heartbeat); a dead console
// must not be taken as an e-stop by itself: the console is optional.

#include <cstddef>
#include <cstdint>
#include <string>
#include <type_traits>

#include "drivesim/shm/segment.hpp"
#include "drivesim/shm/seqlock.hpp"

namespace drivesim::shm {

inline constexpr std::uint64_t kOperatorMagic = 0x5245504f4d495344ull;  // "DSIMOPER" little-endian
inline constexpr std::uint32_t kOperatorLayoutVersion = 1;  // this segment's own layout version

enum class OperatorCommandKind : std::uint32_t {
  kNone = 0,      // never sent
  kEstop = 1,     // stop now: the motion supervisor parks the platform, the vehicle brakes
  kSafeHome = 2,  // bring the platform to its home (neutral, then parked) without a fault
  kResume = 3,    // hand a parked platform back to the washout (after e-stop or safe home)
  kClear = 4,     // clear latched faults (including an e-stop) without resuming
};

enum class OperatorSource : std::uint32_t {
  kUnknown = 0,
  kConsole = 1,  // a person at drivesim-console
  kTool = 2,     // a command-line tool or a test
};

struct OperatorCommand {
  std::uint64_t seq;         // from 1, +1 per command; 0: no command yet
  std::int64_t time_ns;      // when the command was given, CLOCK_MONOTONIC [ns]
  OperatorCommandKind kind;  // what to do
  OperatorSource source;     // who gave it
  std::int32_t source_pid;   // the writer's pid
  std::uint32_t reserved0;   // zero
  std::uint64_t reserved1;   // zero
};
static_assert(std::is_trivially_copyable_v<OperatorCommand>);
static_assert(sizeof(OperatorCommand) == 40);

struct OperatorSegment {
  SegmentHeader header;  // must be first
  SeqlockSlot<OperatorCommand> command;
};
static_assert(std::is_standard_layout_v<OperatorSegment>);
static_assert(offsetof(OperatorSegment, header) == 0);

// "/drivesim.<instance>.operator"; instance names are [A-Za-z0-9_-]{1,32}.
inline std::string operator_segment_name(const std::string& instance) {
  return "/drivesim." + instance + ".operator";
}

inline const char* to_string(OperatorCommandKind k) noexcept {
  switch (k) {
    case OperatorCommandKind::kNone:
      return "none";
    case OperatorCommandKind::kEstop:
      return "estop";
    case OperatorCommandKind::kSafeHome:
      return "safe_home";
    case OperatorCommandKind::kResume:
      return "resume";
    case OperatorCommandKind::kClear:
      return "clear";
  }
  return "invalid";
}

// Reader side, one per consumer (core, DAQ), kept in the consumer's own memory. rt-safe.
class OperatorMailboxReader {
 public:
  // True once per new command (seq above the last one returned), with it in `out`. A slot that
  // was never written, is mid-store past the retries, or holds an unknown kind gives false. A
  // reader that attaches late sees the newest command given before it came (an e-stop given
  // while the core was starting is acted on); it may compare time_ns with its own start.
  bool poll(const OperatorSegment& seg, OperatorCommand& out) noexcept {
    OperatorCommand c;
    if (seg.command.load(c, 4) != ReadStatus::kOk) return false;
    if (c.seq <= last_seq_) return false;
    last_seq_ = c.seq;  // an unknown kind is consumed, not retried every tick
    if (c.kind == OperatorCommandKind::kNone ||
        static_cast<std::uint32_t>(c.kind) >
            static_cast<std::uint32_t>(OperatorCommandKind::kClear))
      return false;
    out = c;
    return true;
  }
  std::uint64_t last_seq() const noexcept { return last_seq_; }

 private:
  std::uint64_t last_seq_ = 0;
};

}  // namespace drivesim::shm
