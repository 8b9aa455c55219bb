#pragma once
// Single-producer single-consumer ring in shared memory, with two overflow policies:
//
//  kDropNewest       a full ring refuses the new message (push returns false). The classic
//                    head/tail protocol: the consumer never reads a slot the producer may be
//                    writing.
//  kOverwriteOldest  push always succeeds and overwrites the oldest message. The producer never
//                    looks at the consumer; a lapped consumer detects it through a per-slot
//                    sequence number (a seqlock per slot), skips to the oldest message that can
//                    still be intact, and counts exactly the messages it lost.
//
// The shared part (SpscRing) holds only indices, counters and slots: no pointers, so peers may
// map it at different addresses. RingProducer / RingConsumer are process-local handles that
// keep cached copies of the other side's index so the hot path rarely touches a shared line.
// push() and pop() are wait-free, take no lock, allocate nothing and make no system call.
//
// RingTap is a second, non-consuming reader for a kOverwriteOldest ring: it keeps its own
// process-local cursor and never writes shared memory, so it neither takes the consumer claim
// nor moves the consumer's tail or counters. Any number of taps may read beside the one consumer
// (the recorder taps the telemetry ring the DDS bridge consumes). A lapped tap detects it by the
// same per-slot sequence and counts exactly what it lost (lost()); it cannot slow the producer.
//
// Counters, exact whenever the ring is quiescent:
//   pushed          push() calls, accepted or not
//   dropped_newest  refused by a full kDropNewest ring
//   popped          messages handed to the consumer
//   overwritten     messages the consumer lost to kOverwriteOldest
//   kDropNewest:      pushed == popped + dropped_newest + in ring
//   kOverwriteOldest: pushed == popped + overwritten + in ring

#include <algorithm>
#include <atomic>
#include <cstddef>
#include <cstdint>
#include <cstring>
#include <string>
#include <type_traits>

#include "drivesim/shm/segment.hpp"
#include "drivesim/shm/seqlock.hpp"

namespace drivesim::shm {

static_assert(std::atomic<std::uint32_t>::is_always_lock_free);
static_assert(std::atomic<std::uint64_t>::is_always_lock_free);
static_assert(std::atomic<std::int32_t>::is_always_lock_free);

enum class OverflowPolicy : std::uint32_t { kDropNewest = 1, kOverwriteOldest = 2 };

inline constexpr std::uint64_t kRingMagic = 0x474e49524d495344ull;  // "DSIMRING" little-endian

template <class T, std::size_t Capacity>
class RingProducer;
template <class T, std::size_t Capacity>
class RingConsumer;
template <class T, std::size_t Capacity>
class RingTap;

template <class T, std::size_t Capacity>
struct SpscRing {  // lives in shared memory
  static_assert(std::is_trivially_copyable_v<T>);
  static_assert(Capacity >= 2 && (Capacity & (Capacity - 1)) == 0,
                "Capacity must be a power of two >= 2");

  using value_type = T;
  static constexpr std::size_t kCapacity = Capacity;

  struct Stats {
    std::uint64_t pushed;
    std::uint64_t dropped_newest;
    std::uint64_t overwritten;
    std::uint64_t popped;
  };

  // By the segment creator, before mark_ready and before any handle exists.
  void init(OverflowPolicy policy) noexcept {
    control_.policy.store(static_cast<std::uint32_t>(policy), std::memory_order_relaxed);
    control_.capacity = Capacity;
    control_.message_size = sizeof(T);
    control_.slot_size = sizeof(Slot);
    producer_.head.store(0, std::memory_order_relaxed);
    producer_.pushed.store(0, std::memory_order_relaxed);
    producer_.dropped_newest.store(0, std::memory_order_relaxed);
    consumer_.tail.store(0, std::memory_order_relaxed);
    consumer_.popped.store(0, std::memory_order_relaxed);
    consumer_.overwritten.store(0, std::memory_order_relaxed);
    claims_.producer_pid.store(0, std::memory_order_relaxed);
    claims_.consumer_pid.store(0, std::memory_order_relaxed);
    for (auto& s : slots_) s.seq.store(0, std::memory_order_relaxed);
    control_.magic.store(kRingMagic, std::memory_order_release);  // last: "initialised"
  }

  OverflowPolicy policy() const noexcept {
    return static_cast<OverflowPolicy>(control_.policy.load(std::memory_order_relaxed));
  }

  // Configure-time only (kill(2)): succeed if unclaimed, already ours, or the holder is dead.
  bool try_claim_producer(std::int32_t pid) noexcept { return claim(claims_.producer_pid, pid); }
  bool try_claim_consumer(std::int32_t pid) noexcept { return claim(claims_.consumer_pid, pid); }
  void release_producer(std::int32_t pid) noexcept { release(claims_.producer_pid, pid); }
  void release_consumer(std::int32_t pid) noexcept { release(claims_.consumer_pid, pid); }
  std::int32_t producer_pid() const noexcept {
    return claims_.producer_pid.load(std::memory_order_acquire);
  }
  std::int32_t consumer_pid() const noexcept {
    return claims_.consumer_pid.load(std::memory_order_acquire);
  }

  // Anyone may read. Consumer side first, so a live snapshot never shows popped > pushed.
  Stats stats() const noexcept {
    Stats s{};
    s.popped = consumer_.popped.load(std::memory_order_acquire);
    s.overwritten = consumer_.overwritten.load(std::memory_order_acquire);
    s.dropped_newest = producer_.dropped_newest.load(std::memory_order_acquire);
    s.pushed = producer_.pushed.load(std::memory_order_acquire);
    return s;
  }

 private:
  friend class RingProducer<T, Capacity>;
  friend class RingConsumer<T, Capacity>;
  friend class RingTap<T, Capacity>;

  static constexpr std::uint64_t kMask = Capacity - 1;

  // In kOverwriteOldest, message i (0-based) is in slot i & kMask; its seq is 2i+1 while it is
  // being written and 2i+2 once complete. 0: never written. kDropNewest leaves seq alone.
  struct alignas(64) Slot {
    std::atomic<std::uint64_t> seq;
    detail::AtomicWords<T> data;
  };

  struct alignas(64) ControlLine {  // written once by init()
    std::atomic<std::uint64_t> magic;
    std::atomic<std::uint32_t> policy;
    std::uint32_t reserved;
    std::uint64_t capacity;
    std::uint64_t message_size;
    std::uint64_t slot_size;
  };
  // Each side owns two lines: its index, which the other side polls, alone on the first; its
  // counters on the second, so that counting never steals the line the other side is polling.
  struct alignas(64) ProducerSide {   // written only by the producer
    std::atomic<std::uint64_t> head;  // messages published
    alignas(64) std::atomic<std::uint64_t> pushed;
    std::atomic<std::uint64_t> dropped_newest;
  };
  struct alignas(64) ConsumerSide {   // written only by the consumer
    std::atomic<std::uint64_t> tail;  // messages consumed or skipped
    alignas(64) std::atomic<std::uint64_t> popped;
    std::atomic<std::uint64_t> overwritten;
  };
  struct alignas(64) ClaimLine {
    std::atomic<std::int32_t> producer_pid;
    std::atomic<std::int32_t> consumer_pid;
  };

  static bool claim(std::atomic<std::int32_t>& holder, std::int32_t pid) noexcept {
    if (pid <= 0) return false;
    for (int i = 0; i < 8; ++i) {  // bounded: the value only changes on a racing claim
      std::int32_t cur = holder.load(std::memory_order_acquire);
      if (cur == pid) return true;
      if (cur != 0 && process_alive(cur)) return false;
      if (holder.compare_exchange_strong(cur, pid, std::memory_order_acq_rel)) return true;
    }
    return false;
  }
  static void release(std::atomic<std::int32_t>& holder, std::int32_t pid) noexcept {
    std::int32_t expected = pid;
    holder.compare_exchange_strong(expected, 0, std::memory_order_acq_rel);
  }

  // Throws SegmentError unless init() ran for this very T and Capacity.
  void validate() const {
    if (control_.magic.load(std::memory_order_acquire) != kRingMagic) {
      throw SegmentError(SegmentError::Code::kNotReady, "ring not initialised (no ring magic)");
    }
    auto mismatch = [](const char* what, std::uint64_t shared, std::uint64_t local) {
      throw SegmentError(SegmentError::Code::kSizeMismatch,
                         std::string("ring ") + what + " is " + std::to_string(shared) +
                             " in shared memory, this program expects " + std::to_string(local) +
                             " (rebuild the peers from the same source)");
    };
    if (control_.capacity != Capacity) mismatch("capacity", control_.capacity, Capacity);
    if (control_.message_size != sizeof(T)) {
      mismatch("message size", control_.message_size, sizeof(T));
    }
    if (control_.slot_size != sizeof(Slot)) mismatch("slot size", control_.slot_size, sizeof(Slot));
    const auto p = control_.policy.load(std::memory_order_relaxed);
    if (p != static_cast<std::uint32_t>(OverflowPolicy::kDropNewest) &&
        p != static_cast<std::uint32_t>(OverflowPolicy::kOverwriteOldest)) {
      throw SegmentError(SegmentError::Code::kBadMagic,
                         "ring overflow policy " + std::to_string(p) + " is not valid");
    }
  }

  ControlLine control_;
  ProducerSide producer_;
  ConsumerSide consumer_;
  ClaimLine claims_;
  Slot slots_[Capacity];
};

template <class T, std::size_t Capacity>
class RingProducer {  // process-local; one per ring at a time
 public:
  using Ring = SpscRing<T, Capacity>;

  // Resumes where a previous (possibly crashed) producer stopped. Throws SegmentError if the
  // ring is not initialised or was built for another T or Capacity.
  explicit RingProducer(Ring& ring) : ring_(&ring) {
    ring.validate();
    overwrite_ = ring.policy() == OverflowPolicy::kOverwriteOldest;
    head_ = ring.producer_.head.load(std::memory_order_acquire);
    cached_tail_ = ring.consumer_.tail.load(std::memory_order_acquire);
    dropped_ = ring.producer_.dropped_newest.load(std::memory_order_relaxed);
    // A predecessor killed between its counter and head stores left pushed one ahead.
    pushed_ = head_ + (overwrite_ ? 0 : dropped_);
    ring.producer_.pushed.store(pushed_, std::memory_order_relaxed);
  }

  // Wait-free. kDropNewest: false (and dropped_newest counted) when full.
  // kOverwriteOldest: always writes, overwriting the oldest message; returns true.
  bool push(const T& msg) noexcept {
    Ring& r = *ring_;
    const std::uint64_t h = head_;
    auto& slot = r.slots_[h & Ring::kMask];
    if (overwrite_) {
      slot.seq.store(2 * h + 1, std::memory_order_relaxed);
      std::atomic_thread_fence(std::memory_order_release);  // odd seq before any payload word
      slot.data.store(msg);
      slot.seq.store(2 * h + 2, std::memory_order_release);
    } else {
      if (h - cached_tail_ >= Capacity) {
        // Only a ring that looks full reads the consumer's line; a dead consumer costs this.
        cached_tail_ = r.consumer_.tail.load(std::memory_order_acquire);
        if (h - cached_tail_ >= Capacity) {
          r.producer_.dropped_newest.store(++dropped_, std::memory_order_relaxed);
          r.producer_.pushed.store(++pushed_, std::memory_order_relaxed);
          return false;
        }
      }
      slot.data.store(msg);  // the consumer does not read this slot until it sees the new head
    }
    // pushed before head: whoever sees the message also sees it counted (stats()).
    r.producer_.pushed.store(++pushed_, std::memory_order_relaxed);
    head_ = h + 1;
    r.producer_.head.store(head_, std::memory_order_release);
    return true;
  }

  OverflowPolicy policy() const noexcept {
    return overwrite_ ? OverflowPolicy::kOverwriteOldest : OverflowPolicy::kDropNewest;
  }

 private:
  Ring* ring_;  // process-local handle: a pointer is fine here, never in shared memory
  bool overwrite_ = false;
  std::uint64_t head_ = 0;
  std::uint64_t cached_tail_ = 0;
  std::uint64_t pushed_ = 0;
  std::uint64_t dropped_ = 0;
};

template <class T, std::size_t Capacity>
class RingConsumer {  // process-local; one per ring at a time
 public:
  using Ring = SpscRing<T, Capacity>;

  // A lapped read is retried this many times (each retry skips at least one lost message)
  // before pop() gives up for this call; only a producer that keeps lapping us hits it.
  static constexpr int kMaxPopAttempts = 16;

  // Resumes at the shared tail. Throws SegmentError like RingProducer.
  explicit RingConsumer(Ring& ring) : ring_(&ring) {
    ring.validate();
    overwrite_ = ring.policy() == OverflowPolicy::kOverwriteOldest;
    tail_ = ring.consumer_.tail.load(std::memory_order_acquire);
    cached_head_ = tail_;
    popped_ = ring.consumer_.popped.load(std::memory_order_relaxed);
    overwritten_ = ring.consumer_.overwritten.load(std::memory_order_relaxed);
  }

  // Wait-free; false when empty. `out` is written only when it returns true.
  bool pop(T& out) noexcept { return overwrite_ ? pop_overwrite(out) : pop_drop(out); }

  std::uint64_t lost() const noexcept { return lost_; }  // lost to overwrite, by this handle

  // Approximate: messages published and not yet consumed (a lapped backlog counts as Capacity).
  std::size_t available() const noexcept {
    const std::uint64_t h = ring_->producer_.head.load(std::memory_order_acquire);
    return static_cast<std::size_t>(std::min<std::uint64_t>(h - std::min(h, tail_), Capacity));
  }

 private:
  bool pop_drop(T& out) noexcept {
    Ring& r = *ring_;
    const std::uint64_t t = tail_;
    if (t == cached_head_) {
      cached_head_ = r.producer_.head.load(std::memory_order_acquire);
      if (t == cached_head_) return false;
    }
    r.slots_[t & Ring::kMask].data.load(out);
    tail_ = t + 1;
    r.consumer_.tail.store(tail_, std::memory_order_release);  // slot may now be reused
    r.consumer_.popped.store(++popped_, std::memory_order_release);
    return true;
  }

  bool pop_overwrite(T& out) noexcept {
    Ring& r = *ring_;
    std::uint64_t t = tail_;
    std::uint64_t skipped = 0;
    bool got = false;
    for (int attempt = 0; attempt < kMaxPopAttempts; ++attempt) {
      if (t >= cached_head_) {
        cached_head_ = r.producer_.head.load(std::memory_order_acquire);
        if (t >= cached_head_) break;  // empty
      }
      const auto& slot = r.slots_[t & Ring::kMask];
      const std::uint64_t complete = 2 * t + 2;
      const std::uint64_t s1 = slot.seq.load(std::memory_order_acquire);
      if (s1 == complete) {
        alignas(T) unsigned char buf[sizeof(T)];  // validated before it reaches `out`
        slot.data.load_bytes(buf);
        std::atomic_thread_fence(std::memory_order_acquire);  // payload loads before re-check
        if (slot.seq.load(std::memory_order_relaxed) == complete) {
          std::memcpy(&out, buf, sizeof(T));
          ++t;
          got = true;
          break;
        }
      } else if (s1 < complete) {
        break;  // cannot happen for t < head unless the ring was re-initialised under us
      }
      // Message t is being or has been overwritten: it is lost. Every message older than
      // head - Capacity is lost too; head - Capacity itself may still be intact.
      cached_head_ = r.producer_.head.load(std::memory_order_acquire);
      const std::uint64_t oldest = cached_head_ > Capacity ? cached_head_ - Capacity : 0;
      const std::uint64_t next = std::max(t + 1, oldest);
      skipped += next - t;
      t = next;
    }
    if (skipped != 0) {
      lost_ += skipped;
      r.consumer_.overwritten.store(overwritten_ += skipped, std::memory_order_release);
    }
    if (t != tail_) {
      tail_ = t;
      r.consumer_.tail.store(t, std::memory_order_release);
    }
    if (got) r.consumer_.popped.store(++popped_, std::memory_order_release);
    return got;
  }

  Ring* ring_;  // process-local handle
  bool overwrite_ = false;
  std::uint64_t tail_ = 0;
  std::uint64_t cached_head_ = 0;
  std::uint64_t popped_ = 0;
  std::uint64_t overwritten_ = 0;
  std::uint64_t lost_ = 0;
};

template <class T, std::size_t Capacity>
class RingTap {  // process-local; any number per ring; reads only
 public:
  using Ring = SpscRing<T, Capacity>;

  enum class Start {
    kOldest,  // the oldest message the ring may still hold (head - Capacity, or 0)
    kNewest,  // only messages published after construction
  };

  // Bounded like RingConsumer::pop: each retry skips at least one lost message.
  static constexpr int kMaxReadAttempts = 16;

  // Throws SegmentError if the ring is not initialised, was built for another T or Capacity, or
  // is not kOverwriteOldest (a kDropNewest producer reuses a slot as soon as the consumer frees
  // it and marks nothing in it, so a tap could not tell a torn read).
  explicit RingTap(const Ring& ring, Start start = Start::kOldest) : ring_(&ring) {
    ring.validate();
    if (ring.policy() != OverflowPolicy::kOverwriteOldest) {
      throw SegmentError(SegmentError::Code::kBadMagic,
                         "a ring tap needs an overwrite-oldest ring (per-slot sequence numbers)");
    }
    cached_head_ = ring.producer_.head.load(std::memory_order_acquire);
    if (start == Start::kNewest) {
      next_ = cached_head_;
    } else {
      next_ = cached_head_ > Capacity ? cached_head_ - Capacity : 0;
    }
    first_ = next_;
  }

  // Wait-free, never writes shared memory; false when caught up. `out` is written only when it
  // returns true. Messages overwritten before this tap read them are added to lost().
  bool read(T& out) noexcept {
    const Ring& r = *ring_;
    std::uint64_t t = next_;
    bool got = false;
    for (int attempt = 0; attempt < kMaxReadAttempts; ++attempt) {
      if (t >= cached_head_) {
        cached_head_ = r.producer_.head.load(std::memory_order_acquire);
        if (t >= cached_head_) break;  // caught up
      }
      const auto& slot = r.slots_[t & Ring::kMask];
      const std::uint64_t complete = 2 * t + 2;
      const std::uint64_t s1 = slot.seq.load(std::memory_order_acquire);
      if (s1 == complete) {
        alignas(T) unsigned char buf[sizeof(T)];  // validated before it reaches `out`
        slot.data.load_bytes(buf);
        std::atomic_thread_fence(std::memory_order_acquire);  // payload loads before re-check
        if (slot.seq.load(std::memory_order_relaxed) == complete) {
          std::memcpy(&out, buf, sizeof(T));
          ++t;
          got = true;
          break;
        }
      } else if (s1 < complete) {
        break;  // only if the ring was re-initialised under us
      }
      // Overwritten (or being overwritten): lost, and so is everything older than head - Capacity.
      cached_head_ = r.producer_.head.load(std::memory_order_acquire);
      const std::uint64_t oldest = cached_head_ > Capacity ? cached_head_ - Capacity : 0;
      const std::uint64_t next = std::max(t + 1, oldest);
      lost_ += next - t;
      t = next;
    }
    next_ = t;
    if (got) ++read_;
    return got;
  }

  std::uint64_t lost() const noexcept { return lost_; }  // overwritten before this tap read them
  std::uint64_t read_count() const noexcept { return read_; }
  std::uint64_t start_index() const noexcept { return first_; }  // messages before the tap began
  std::uint64_t next_index() const noexcept { return next_; }    // 0-based index read next
  // Approximate: published and not yet read (a lapped backlog counts as Capacity).
  std::size_t available() const noexcept {
    const std::uint64_t h = ring_->producer_.head.load(std::memory_order_acquire);
    return static_cast<std::size_t>(std::min<std::uint64_t>(h - std::min(h, next_), Capacity));
  }

 private:
  const Ring* ring_;  // process-local handle
  std::uint64_t next_ = 0;
  std::uint64_t first_ = 0;
  std::uint64_t cached_head_ = 0;
  std::uint64_t read_ = 0;
  std::uint64_t lost_ = 0;
};

}  // namespace drivesim::shm
