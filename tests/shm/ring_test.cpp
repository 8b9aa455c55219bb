// SpscRing: single-process semantics, then cross-process stress through fork() with 272-byte
// messages whose payload is a function of their sequence number (a torn read is detectable).
// No assertion depends on timing: overflow is forced by making the consumer wait until the
// producer has pushed more than the ring holds.
#include <gtest/gtest.h>
#include <signal.h>
#include <sys/mman.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cstring>
#include <functional>
#include <memory>
#include <random>
#include <string>
#include <vector>

#include "drivesim/shm/core_segment.hpp"
#include "drivesim/shm/messages.hpp"
#include "drivesim/shm/segment.hpp"
#include "drivesim/shm/spsc_ring.hpp"

namespace shm = drivesim::shm;
using shm::OverflowPolicy;

namespace {

constexpr std::uint64_t kMagic = 0x474e495254534544ull;  // "DESTRING"
constexpr std::uint32_t kVersion = 1;

// ---------------------------------------------------------------- messages

struct StressMsg {
  std::uint64_t seq;
  std::uint64_t payload[69];
};
static_assert(sizeof(StressMsg) == sizeof(shm::TelemetrySample));

constexpr std::uint64_t word(std::uint64_t seq, std::size_t i) {
  return ((seq + 1) * 0x9e3779b97f4a7c15ull) ^ ((i + 1) * 0xbf58476d1ce4e5b9ull);
}
StressMsg make_msg(std::uint64_t seq) {
  StressMsg m{};
  m.seq = seq;
  for (std::size_t i = 0; i < 69; ++i) m.payload[i] = word(seq, i);
  return m;
}
bool valid(const StressMsg& m) {
  for (std::size_t i = 0; i < 69; ++i) {
    if (m.payload[i] != word(m.seq, i)) return false;
  }
  return true;
}

struct Small {
  std::uint64_t seq;
  std::uint32_t check;
  std::uint32_t pad;
};
Small small(std::uint64_t seq) { return {seq, static_cast<std::uint32_t>(seq * 7 + 1), 0}; }

// ---------------------------------------------------------------- processes

std::string unique_name(const char* tag) {
  static int counter = 0;
  return "/dst." + std::to_string(::getpid()) + "." + std::to_string(counter++) + "." + tag;
}

// A forked child running f; killed and reaped by the destructor if still around, so a failing
// assertion in the parent never leaves a producer spinning.
class Child {
 public:
  explicit Child(const std::function<int()>& f) {
    pid_ = ::fork();
    if (pid_ == 0) {
      int rc = 97;
      try {
        rc = f();
      } catch (...) {
        rc = 98;
      }
      ::_exit(rc);
    }
  }
  ~Child() {
    if (pid_ > 0 && !reaped_) {
      ::kill(pid_, SIGKILL);
      ::waitpid(pid_, &status_, 0);
    }
  }
  Child(const Child&) = delete;
  Child& operator=(const Child&) = delete;

  pid_t pid() const { return pid_; }
  bool exited() {
    if (!reaped_ && ::waitpid(pid_, &status_, WNOHANG) == pid_) reaped_ = true;
    return reaped_;
  }
  void wait() {
    if (!reaped_ && ::waitpid(pid_, &status_, 0) == pid_) reaped_ = true;
  }
  // Exit code, or -signal if killed.
  int result() {
    wait();
    if (WIFEXITED(status_)) return WEXITSTATUS(status_);
    if (WIFSIGNALED(status_)) return -WTERMSIG(status_);
    return -1000;
  }

 private:
  pid_t pid_ = -1;
  bool reaped_ = false;
  int status_ = 0;
};

// Consumer-side bookkeeping: strictly increasing, valid, and the gaps between what arrived.
struct Tally {
  std::uint64_t received = 0;
  std::uint64_t next = 0;     // seq expected next if nothing is lost
  std::uint64_t gaps = 0;     // sum of seq jumps beyond next
  std::uint64_t invalid = 0;  // torn or corrupt payloads
  std::uint64_t backwards = 0;

  void take(const StressMsg& m) {
    ++received;
    if (!valid(m)) ++invalid;
    if (m.seq < next) {
      ++backwards;
      return;
    }
    gaps += m.seq - next;
    next = m.seq + 1;
  }
};

void spin(unsigned n) {
  for (unsigned i = 0; i < n; ++i) shm::detail::cpu_relax();
}

// ---------------------------------------------------------------- single process

template <std::size_t Cap, class T = Small>
std::unique_ptr<shm::SpscRing<T, Cap>> make_ring(OverflowPolicy policy) {
  auto r = std::make_unique<shm::SpscRing<T, Cap>>();  // value-initialised: zeroed
  r->init(policy);
  return r;
}

TEST(SpscRing, InitSetsPolicyAndZeroCounters) {
  auto a = make_ring<8>(OverflowPolicy::kDropNewest);
  auto b = make_ring<8>(OverflowPolicy::kOverwriteOldest);
  EXPECT_EQ(a->policy(), OverflowPolicy::kDropNewest);
  EXPECT_EQ(b->policy(), OverflowPolicy::kOverwriteOldest);
  const auto s = a->stats();
  EXPECT_EQ(s.pushed + s.popped + s.dropped_newest + s.overwritten, 0u);
  EXPECT_EQ(a->producer_pid(), 0);
  const shm::RingProducer<Small, 8> p(*b);
  EXPECT_EQ(p.policy(), OverflowPolicy::kOverwriteOldest);
}

TEST(SpscRing, HandlesRefuseAnUninitialisedRing) {
  auto r = std::make_unique<shm::SpscRing<Small, 8>>();
  try {
    shm::RingProducer<Small, 8> p(*r);
    FAIL() << "no throw";
  } catch (const shm::SegmentError& e) {
    EXPECT_EQ(e.code(), shm::SegmentError::Code::kNotReady);
  }
  EXPECT_THROW((shm::RingConsumer<Small, 8>(*r)), shm::SegmentError);
}

TEST(SpscRing, HandlesRefuseAForeignMessageSizeOrCapacity) {
  struct Other {
    std::uint64_t a, b, c;
  };
  using Mine = shm::SpscRing<Small, 8>;
  using Theirs = shm::SpscRing<Other, 8>;
  using Bigger = shm::SpscRing<Small, 16>;
  // As two peers built from different sources would see the same bytes.
  const std::size_t len = std::max({sizeof(Mine), sizeof(Theirs), sizeof(Bigger)});
  void* mem = ::mmap(nullptr, len, PROT_READ | PROT_WRITE, MAP_SHARED | MAP_ANONYMOUS, -1, 0);
  ASSERT_NE(mem, MAP_FAILED);
  std::launder(static_cast<Mine*>(mem))->init(OverflowPolicy::kDropNewest);
  auto expect = [](auto make, const std::string& what) {
    try {
      make();
      ADD_FAILURE() << "no throw for " << what;
    } catch (const shm::SegmentError& e) {
      EXPECT_EQ(e.code(), shm::SegmentError::Code::kSizeMismatch) << e.what();
      EXPECT_NE(std::string(e.what()).find(what), std::string::npos) << e.what();
    }
  };
  expect([&] { shm::RingConsumer<Other, 8> c(*std::launder(static_cast<Theirs*>(mem))); },
         "message size is 16 in shared memory, this program expects 24");
  expect([&] { shm::RingProducer<Small, 16> p(*std::launder(static_cast<Bigger*>(mem))); },
         "capacity is 8 in shared memory, this program expects 16");
  ::munmap(mem, len);
}

TEST(SpscRing, DropNewestRefusesWhenFullAndCountsExactly) {
  auto r = make_ring<8>(OverflowPolicy::kDropNewest);
  shm::RingProducer<Small, 8> p(*r);
  shm::RingConsumer<Small, 8> c(*r);
  Small m{};
  EXPECT_FALSE(c.pop(m));
  for (std::uint64_t i = 0; i < 8; ++i) EXPECT_TRUE(p.push(small(i)));
  EXPECT_EQ(c.available(), 8u);
  EXPECT_FALSE(p.push(small(8)));
  EXPECT_FALSE(p.push(small(9)));
  auto s = r->stats();
  EXPECT_EQ(s.pushed, 10u);
  EXPECT_EQ(s.dropped_newest, 2u);
  for (std::uint64_t i = 0; i < 8; ++i) {
    ASSERT_TRUE(c.pop(m));
    EXPECT_EQ(m.seq, i);
    EXPECT_EQ(m.check, small(i).check);
  }
  EXPECT_FALSE(c.pop(m));
  EXPECT_EQ(c.lost(), 0u);
  s = r->stats();
  EXPECT_EQ(s.popped, 8u);
  EXPECT_EQ(s.overwritten, 0u);
  EXPECT_EQ(s.pushed, s.popped + s.dropped_newest);
}

TEST(SpscRing, DropNewestWrapsAroundManyTimesInOrder) {
  auto r = make_ring<8>(OverflowPolicy::kDropNewest);
  shm::RingProducer<Small, 8> p(*r);
  shm::RingConsumer<Small, 8> c(*r);
  std::uint64_t sent = 0;
  std::uint64_t got = 0;
  std::uint64_t refused = 0;
  Small m{};
  for (int round = 0; round < 20000; ++round) {
    const int burst = round % 11;  // every fill level, every wrap position, and overfull
    for (int i = 0; i < burst; ++i) {
      const bool room = sent - got < 8;
      ASSERT_EQ(p.push(small(sent)), room) << "round " << round;
      if (room) {
        ++sent;
      } else {
        ++refused;
      }
    }
    const int take = (round * 5) % 10;
    for (int i = 0; i < take && c.pop(m); ++i) {
      ASSERT_EQ(m.seq, got++);
      ASSERT_EQ(m.check, small(m.seq).check);
    }
    ASSERT_EQ(c.available(), sent - got);
  }
  while (c.pop(m)) ASSERT_EQ(m.seq, got++);
  EXPECT_EQ(got, sent);
  EXPECT_GT(refused, 0u);
  const auto s = r->stats();
  EXPECT_EQ(s.dropped_newest, refused);
  EXPECT_EQ(s.pushed, sent + refused);
  EXPECT_EQ(s.popped, got);
}

TEST(SpscRing, OverwriteOldestKeepsTheNewestAndCountsTheLost) {
  auto r = make_ring<4>(OverflowPolicy::kOverwriteOldest);
  shm::RingProducer<Small, 4> p(*r);
  shm::RingConsumer<Small, 4> c(*r);
  for (std::uint64_t i = 0; i < 10; ++i) EXPECT_TRUE(p.push(small(i)));
  EXPECT_EQ(c.available(), 4u);
  Small m{};
  for (std::uint64_t want = 6; want < 10; ++want) {
    ASSERT_TRUE(c.pop(m));
    EXPECT_EQ(m.seq, want);
    EXPECT_EQ(m.check, small(want).check);
  }
  EXPECT_FALSE(c.pop(m));
  EXPECT_EQ(c.lost(), 6u);
  auto s = r->stats();
  EXPECT_EQ(s.pushed, 10u);
  EXPECT_EQ(s.popped, 4u);
  EXPECT_EQ(s.overwritten, 6u);
  EXPECT_EQ(s.dropped_newest, 0u);

  // Lapped by exactly one capacity, then partly consumed, then lapped again.
  for (std::uint64_t i = 10; i < 18; ++i) p.push(small(i));
  ASSERT_TRUE(c.pop(m));
  EXPECT_EQ(m.seq, 14u);
  for (std::uint64_t i = 18; i < 21; ++i) p.push(small(i));
  // Slots now hold 17, 18, 19, 20: 15 and 16 were overwritten by 19 and 20.
  for (std::uint64_t want : {17u, 18u}) {
    ASSERT_TRUE(c.pop(m));
    EXPECT_EQ(m.seq, want);
  }
  EXPECT_EQ(c.lost(), 6u + 4u + 2u);
  s = r->stats();
  EXPECT_EQ(c.lost(), s.overwritten);
  EXPECT_EQ(s.pushed, s.popped + s.overwritten + c.available());
}

TEST(SpscRing, ADeadConsumerNeverBlocksTheProducer) {
  auto d = make_ring<64>(OverflowPolicy::kDropNewest);
  shm::RingProducer<Small, 64> pd(*d);
  std::uint64_t accepted = 0;
  for (std::uint64_t i = 0; i < 1'000'000; ++i) accepted += pd.push(small(i)) ? 1u : 0u;
  EXPECT_EQ(accepted, 64u);
  EXPECT_EQ(d->stats().dropped_newest, 1'000'000u - 64u);

  auto o = make_ring<64>(OverflowPolicy::kOverwriteOldest);
  shm::RingProducer<Small, 64> po(*o);
  for (std::uint64_t i = 0; i < 1'000'000; ++i) ASSERT_TRUE(po.push(small(i)));
  shm::RingConsumer<Small, 64> c(*o);  // a consumer arriving late gets the newest 64
  Small m{};
  ASSERT_TRUE(c.pop(m));
  EXPECT_EQ(m.seq, 1'000'000u - 64u);
  EXPECT_EQ(c.lost(), 1'000'000u - 64u);
}

TEST(SpscRing, NewHandlesResumeWhereTheOldOnesStopped) {
  for (auto policy : {OverflowPolicy::kDropNewest, OverflowPolicy::kOverwriteOldest}) {
    auto r = make_ring<8>(policy);
    std::uint64_t seq = 0;
    std::uint64_t want = 0;
    Small m{};
    for (int gen = 0; gen < 5; ++gen) {
      {
        shm::RingProducer<Small, 8> p(*r);
        for (int i = 0; i < 5; ++i) ASSERT_TRUE(p.push(small(seq++)));
      }
      shm::RingConsumer<Small, 8> c(*r);
      for (int i = 0; i < 5; ++i) {
        ASSERT_TRUE(c.pop(m));
        ASSERT_EQ(m.seq, want++);
      }
    }
    const auto s = r->stats();
    EXPECT_EQ(s.pushed, 25u);
    EXPECT_EQ(s.popped, 25u);
  }
}

TEST(SpscRing, ClaimsAreExclusiveWhileTheHolderLives) {
  auto r = make_ring<8>(OverflowPolicy::kDropNewest);
  const auto me = static_cast<std::int32_t>(::getpid());
  const auto parent = static_cast<std::int32_t>(::getppid());  // alive: it is running us
  EXPECT_TRUE(r->try_claim_producer(me));
  EXPECT_TRUE(r->try_claim_producer(me));  // idempotent
  EXPECT_FALSE(r->try_claim_producer(parent));
  EXPECT_EQ(r->producer_pid(), me);
  r->release_producer(parent);  // not the holder: no effect
  EXPECT_EQ(r->producer_pid(), me);
  r->release_producer(me);
  EXPECT_EQ(r->producer_pid(), 0);
  EXPECT_FALSE(r->try_claim_producer(0));

  Child dead([] { return 0; });
  ASSERT_EQ(dead.result(), 0);  // reaped: its pid no longer exists
  EXPECT_TRUE(r->try_claim_consumer(dead.pid()));
  EXPECT_FALSE(r->try_claim_producer(-1));
  EXPECT_TRUE(r->try_claim_consumer(me));  // the holder is dead
  EXPECT_EQ(r->consumer_pid(), me);
  EXPECT_FALSE(r->try_claim_consumer(parent));
}

TEST(SpscRing, FitsTheCoreSegmentLayout) {
  static_assert(std::is_standard_layout_v<shm::CoreSegment>);
  static_assert(offsetof(shm::CoreSegment, header) == 0);
  static_assert(alignof(shm::SpscRing<shm::TelemetrySample, 8192>) == 64);
  const std::string n = unique_name("core");
  auto w = shm::Segment::create(n, shm::kCoreMagic, shm::kLayoutVersion, sizeof(shm::CoreSegment));
  auto& core = w.as<shm::CoreSegment>();
  core.driver_input.init(OverflowPolicy::kOverwriteOldest);
  core.telemetry.init(OverflowPolicy::kOverwriteOldest);
  core.vehicle_state.init();
  w.mark_ready();
  auto r = shm::Segment::open(n, shm::kCoreMagic, shm::kLayoutVersion, sizeof(shm::CoreSegment));
  shm::RingProducer<shm::DriverInput, 256> cab(r.as<shm::CoreSegment>().driver_input);
  shm::RingConsumer<shm::DriverInput, 256> loop(core.driver_input);
  shm::DriverInput in{};
  in.seq = 1;
  in.throttle = 0.25;
  ASSERT_TRUE(cab.push(in));
  shm::DriverInput out{};
  ASSERT_TRUE(loop.pop(out));
  EXPECT_EQ(out.seq, 1u);
  EXPECT_EQ(out.throttle, 0.25);
  shm::Segment::unlink(n);
}

// ---------------------------------------------------------------- cross process

template <std::size_t Cap>
struct RingLayout {
  shm::SegmentHeader header;
  shm::SpscRing<StressMsg, Cap> ring;
};

struct StressConfig {
  OverflowPolicy policy;
  std::uint64_t messages = 2'000'000;
  bool producer_retries = false;  // push again until accepted (drop-newest, no-overflow run)
  std::uint64_t start_after = 0;  // consumer waits until this many pushes: forces overflow
  unsigned max_delay = 0;         // consumer spins 0 … max_delay pauses after each pop
};

template <std::size_t Cap>
struct StressOutcome {
  Tally tally;
  typename shm::SpscRing<StressMsg, Cap>::Stats stats{};
  std::uint64_t lost = 0;
  int child = -1;
};

// Parent creates the segment and consumes; a forked child opens it (its own mapping) and
// produces cfg.messages messages, then exits. Bounded by the child's exit, not by time.
template <std::size_t Cap>
StressOutcome<Cap> run_stress(const StressConfig& cfg) {
  using Layout = RingLayout<Cap>;
  const std::string n = unique_name("stress");
  auto seg = shm::Segment::create(n, kMagic, kVersion, sizeof(Layout));
  auto& ring = seg.as<Layout>().ring;
  ring.init(cfg.policy);
  seg.mark_ready();
  shm::RingConsumer<StressMsg, Cap> consumer(ring);
  const pid_t parent = ::getpid();

  Child child([&] {
    auto s = shm::Segment::open(n, kMagic, kVersion, sizeof(Layout));
    auto& r = s.as<Layout>().ring;
    if (!r.try_claim_producer(static_cast<std::int32_t>(::getpid()))) return 2;
    shm::RingProducer<StressMsg, Cap> producer(r);
    for (std::uint64_t seq = 0; seq < cfg.messages; ++seq) {
      const StressMsg m = make_msg(seq);
      std::uint64_t tries = 0;
      while (!producer.push(m) && cfg.producer_retries) {
        if ((++tries & 0xffff) == 0 && ::getppid() != parent) return 3;  // orphaned
        shm::detail::cpu_relax();
      }
    }
    return 0;
  });

  StressOutcome<Cap> out;
  while (ring.stats().pushed < cfg.start_after && !child.exited()) shm::detail::cpu_relax();
  std::minstd_rand lcg(12345);
  StressMsg m{};
  for (;;) {
    if (consumer.pop(m)) {
      out.tally.take(m);
      if (cfg.max_delay != 0) spin(static_cast<unsigned>(lcg() % (cfg.max_delay + 1)));
      continue;
    }
    if (child.exited()) {
      while (consumer.pop(m)) out.tally.take(m);  // what the producer left behind
      break;
    }
    shm::detail::cpu_relax();
  }
  out.child = child.result();
  out.stats = ring.stats();
  out.lost = consumer.lost();
  shm::Segment::unlink(n);
  return out;
}

TEST(SpscRingCrossProcess, NoOverflowDeliversEverySeqOnceInOrder) {
  StressConfig cfg{OverflowPolicy::kDropNewest};
  cfg.producer_retries = true;
  const auto o = run_stress<1024>(cfg);
  ASSERT_EQ(o.child, 0);
  EXPECT_EQ(o.tally.received, cfg.messages);
  EXPECT_EQ(o.tally.next, cfg.messages);
  EXPECT_EQ(o.tally.gaps, 0u);
  EXPECT_EQ(o.tally.invalid, 0u);
  EXPECT_EQ(o.tally.backwards, 0u);
  EXPECT_EQ(o.stats.popped, cfg.messages);
  // Every refused attempt counts: pushed == popped + dropped_newest, exactly.
  EXPECT_EQ(o.stats.pushed, o.stats.popped + o.stats.dropped_newest);
  EXPECT_EQ(o.lost, 0u);
}

TEST(SpscRingCrossProcess, DropNewestOverflowIsCountedExactly) {
  constexpr std::size_t kCap = 1024;
  StressConfig cfg{OverflowPolicy::kDropNewest};
  cfg.start_after = 4 * kCap;  // at least 3 × kCap refused before the first pop
  cfg.max_delay = 256;
  const auto o = run_stress<kCap>(cfg);
  ASSERT_EQ(o.child, 0);
  EXPECT_EQ(o.stats.pushed, cfg.messages);
  EXPECT_GE(o.stats.dropped_newest, 3 * kCap);
  EXPECT_EQ(o.tally.received + o.stats.dropped_newest, cfg.messages);
  EXPECT_EQ(o.stats.popped, o.tally.received);
  EXPECT_EQ(o.tally.gaps + (cfg.messages - o.tally.next), o.stats.dropped_newest);
  EXPECT_EQ(o.tally.invalid, 0u);
  EXPECT_EQ(o.tally.backwards, 0u);
  EXPECT_EQ(o.stats.overwritten, 0u);
}

struct OverwriteCase {
  unsigned max_delay;
};
class OverwriteStress : public ::testing::TestWithParam<OverwriteCase> {};

template <std::size_t Cap>
void check_overwrite(unsigned max_delay) {
  StressConfig cfg{OverflowPolicy::kOverwriteOldest};
  cfg.start_after = 4 * Cap;  // lapped at least 3 × Cap before the first pop
  cfg.max_delay = max_delay;
  const auto o = run_stress<Cap>(cfg);
  ASSERT_EQ(o.child, 0);
  EXPECT_EQ(o.stats.pushed, cfg.messages);
  EXPECT_GE(o.stats.overwritten, 3 * Cap);
  EXPECT_EQ(o.tally.received + o.stats.overwritten, cfg.messages);
  EXPECT_EQ(o.stats.popped, o.tally.received);
  EXPECT_EQ(o.tally.next, cfg.messages);  // the newest message always survives
  EXPECT_EQ(o.tally.gaps, o.lost);        // every gap is accounted for, and nothing else
  EXPECT_EQ(o.lost, o.stats.overwritten);
  EXPECT_EQ(o.tally.invalid, 0u);
  EXPECT_EQ(o.tally.backwards, 0u);
  EXPECT_EQ(o.stats.dropped_newest, 0u);
}

TEST_P(OverwriteStress, CountsEveryLostMessageAndNeverTears) {
  // A small ring makes the producer lap the consumer mid-copy often.
  check_overwrite<16>(GetParam().max_delay);
  check_overwrite<1024>(GetParam().max_delay);
}
INSTANTIATE_TEST_SUITE_P(Delays, OverwriteStress,
                         ::testing::Values(OverwriteCase{0}, OverwriteCase{64},
                                           OverwriteCase{1024}),
                         [](const auto& tp) {
                           return "delay" + std::to_string(tp.param.max_delay);
                         });

// The producer is SIGKILLed at a random point; it created the segment and claimed the ring.
class KilledProducer : public ::testing::TestWithParam<OverflowPolicy> {};

TEST_P(KilledProducer, ConsumerDrainsAndAnotherWriterTakesOver) {
  constexpr std::size_t kCap = 256;
  using Layout = RingLayout<kCap>;
  const OverflowPolicy policy = GetParam();
  const std::string n = unique_name("killed");
  int ready[2];
  ASSERT_EQ(::pipe(ready), 0);
  const pid_t parent = ::getpid();

  Child child([&] {
    ::close(ready[0]);
    auto s = shm::Segment::create(n, kMagic, kVersion, sizeof(Layout));
    auto& r = s.as<Layout>().ring;
    r.init(policy);
    if (!r.try_claim_producer(static_cast<std::int32_t>(::getpid()))) return 2;
    s.mark_ready();
    char c = 1;
    if (::write(ready[1], &c, 1) != 1) return 3;
    shm::RingProducer<StressMsg, kCap> producer(r);
    for (std::uint64_t seq = 0; seq < 500'000'000; ++seq) {  // until killed
      const StressMsg m = make_msg(seq);
      std::uint64_t tries = 0;
      while (!producer.push(m)) {
        if ((++tries & 0xffff) == 0 && ::getppid() != parent) return 4;
        shm::detail::cpu_relax();
      }
      s.bump_heartbeat();
    }
    return 0;
  });
  ::close(ready[1]);
  char c = 0;
  ASSERT_EQ(::read(ready[0], &c, 1), 1) << "producer died before the segment was ready";
  ::close(ready[0]);

  auto seg = shm::Segment::open(n, kMagic, kVersion, sizeof(Layout));
  auto& ring = seg.as<Layout>().ring;
  const auto me = static_cast<std::int32_t>(::getpid());
  EXPECT_EQ(ring.producer_pid(), child.pid());
  EXPECT_FALSE(ring.try_claim_producer(me));  // the holder is alive
  EXPECT_TRUE(seg.writer_alive());

  std::random_device rd;
  const std::uint64_t kill_after = std::uniform_int_distribution<std::uint64_t>(1000, 200000)(rd);
  shm::RingConsumer<StressMsg, kCap> consumer(ring);
  Tally tally;
  StressMsg m{};
  for (std::uint64_t idle = 0; tally.received < kill_after;) {
    if (consumer.pop(m)) {
      tally.take(m);
    } else if ((++idle & 0xff) == 0 && child.exited()) {
      break;
    }
  }
  ASSERT_FALSE(child.exited()) << "producer exited early: " << child.result();
  ::kill(child.pid(), SIGKILL);
  ASSERT_EQ(child.result(), -SIGKILL);
  while (consumer.pop(m)) tally.take(m);  // bounded: nobody refills it

  EXPECT_GE(tally.received, kill_after);
  EXPECT_EQ(tally.invalid, 0u);
  EXPECT_EQ(tally.backwards, 0u);
  if (policy == OverflowPolicy::kDropNewest) {
    EXPECT_EQ(tally.gaps, 0u);  // the producer retried: nothing may be missing
  }
  EXPECT_EQ(tally.gaps, consumer.lost());
  EXPECT_FALSE(seg.writer_alive());

  // A new producer takes over the same ring: counters made exact again, sequence continues.
  ASSERT_TRUE(ring.try_claim_producer(me));
  EXPECT_EQ(ring.producer_pid(), me);
  {
    shm::RingProducer<StressMsg, kCap> producer(ring);
    auto s = ring.stats();
    EXPECT_EQ(s.pushed, s.popped + s.dropped_newest + s.overwritten);
    ASSERT_TRUE(producer.push(make_msg(tally.next)));
    ASSERT_TRUE(consumer.pop(m));
    EXPECT_EQ(m.seq, tally.next);
    EXPECT_TRUE(valid(m));
    s = ring.stats();
    EXPECT_EQ(s.pushed, s.popped + s.dropped_newest + s.overwritten);
  }
  ring.release_producer(me);

  // And a new writer replaces the stale segment; our old mapping keeps the old object.
  auto fresh = shm::Segment::create(n, kMagic, kVersion, sizeof(Layout));
  EXPECT_EQ(fresh.header().writer_pid, me);
  EXPECT_EQ(seg.header().writer_pid, child.pid());
  EXPECT_EQ(ring.producer_pid(), 0);
  shm::Segment::unlink(n);
}

INSTANTIATE_TEST_SUITE_P(Policies, KilledProducer,
                         ::testing::Values(OverflowPolicy::kDropNewest,
                                           OverflowPolicy::kOverwriteOldest),
                         [](const auto& tp) {
                           return tp.param == OverflowPolicy::kDropNewest ? "DropNewest"
                                                                          : "OverwriteOldest";
                         });

// ---------------------------------------------------------------- tap (non-consuming reader)

TEST(RingTap, ReadsEverythingWithoutConsumingOrWritingSharedState) {
  auto r = make_ring<16>(OverflowPolicy::kOverwriteOldest);
  shm::RingProducer<Small, 16> p(*r);
  for (std::uint64_t i = 0; i < 10; ++i) ASSERT_TRUE(p.push(small(i)));
  // The whole ring object before and after the tap reads: not one byte may change.
  std::vector<unsigned char> before(sizeof(*r)), after(sizeof(*r));
  std::memcpy(before.data(), static_cast<const void*>(r.get()), sizeof(*r));
  shm::RingTap<Small, 16> tap(*r);
  Small m{};
  for (std::uint64_t i = 0; i < 10; ++i) {
    ASSERT_TRUE(tap.read(m));
    EXPECT_EQ(m.seq, i);
    EXPECT_EQ(m.check, small(i).check);
  }
  EXPECT_FALSE(tap.read(m));
  std::memcpy(after.data(), static_cast<const void*>(r.get()), sizeof(*r));
  EXPECT_EQ(before, after);
  EXPECT_EQ(tap.lost(), 0u);
  EXPECT_EQ(tap.read_count(), 10u);
  // The consumer still gets every message: the tap took none.
  shm::RingConsumer<Small, 16> c(*r);
  for (std::uint64_t i = 0; i < 10; ++i) {
    ASSERT_TRUE(c.pop(m));
    EXPECT_EQ(m.seq, i);
  }
  EXPECT_FALSE(c.pop(m));
  EXPECT_EQ(r->stats().popped, 10u);
}

TEST(RingTap, ALappedTapCountsExactlyWhatItLost) {
  auto r = make_ring<16>(OverflowPolicy::kOverwriteOldest);
  shm::RingProducer<Small, 16> p(*r);
  shm::RingTap<Small, 16> tap(*r);  // starts at message 0
  Small m{};
  for (std::uint64_t i = 0; i < 5; ++i) ASSERT_TRUE(p.push(small(i)));
  for (std::uint64_t i = 0; i < 5; ++i) ASSERT_TRUE(tap.read(m));
  for (std::uint64_t i = 5; i < 105; ++i) ASSERT_TRUE(p.push(small(i)));  // laps the tap
  ASSERT_TRUE(tap.read(m));
  EXPECT_EQ(m.seq, 105u - 16u);  // the oldest message still intact
  EXPECT_EQ(tap.lost(), 105u - 16u - 5u);
  std::uint64_t next = m.seq + 1;
  while (tap.read(m)) EXPECT_EQ(m.seq, next++);
  EXPECT_EQ(next, 105u);
  EXPECT_EQ(tap.read_count() + tap.lost(), 105u);
  // The consumer's counters know nothing of the tap's loss.
  EXPECT_EQ(r->stats().overwritten, 0u);
  EXPECT_EQ(r->stats().popped, 0u);
}

TEST(RingTap, StartsAtTheOldestHeldOrTheNewest) {
  auto r = make_ring<16>(OverflowPolicy::kOverwriteOldest);
  shm::RingProducer<Small, 16> p(*r);
  for (std::uint64_t i = 0; i < 40; ++i) ASSERT_TRUE(p.push(small(i)));
  shm::RingTap<Small, 16> oldest(*r), newest(*r, shm::RingTap<Small, 16>::Start::kNewest);
  EXPECT_EQ(oldest.start_index(), 24u);
  EXPECT_EQ(newest.start_index(), 40u);
  Small m{};
  ASSERT_TRUE(oldest.read(m));
  EXPECT_EQ(m.seq, 24u);
  EXPECT_FALSE(newest.read(m));
  ASSERT_TRUE(p.push(small(40)));
  ASSERT_TRUE(newest.read(m));
  EXPECT_EQ(m.seq, 40u);
  EXPECT_EQ(oldest.lost(), 0u);
  EXPECT_EQ(newest.lost(), 0u);
}

TEST(RingTap, RefusesADropNewestRing) {
  auto r = make_ring<16>(OverflowPolicy::kDropNewest);
  try {
    shm::RingTap<Small, 16> tap(*r);
    FAIL() << "a tap on a drop-newest ring was accepted";
  } catch (const shm::SegmentError& e) {
    EXPECT_NE(std::string(e.what()).find("overwrite-oldest"), std::string::npos) << e.what();
  }
}

// Three processes: a producer, the parent consuming every message (the DDS bridge's role), and a
// tap in its own process that is made to fall behind (the recorder's role). The tap must see
// every message it did not count as lost, in order and untorn, and must leave the consumer's
// accounting exact.
struct TapResult {
  std::uint64_t received, gaps, invalid, backwards, next, lost, read_count;
};

template <std::size_t Cap>
void run_tap_beside_consumer(unsigned tap_delay) {
  using Layout = RingLayout<Cap>;
  constexpr std::uint64_t kMessages = 1'000'000;
  const std::string n = unique_name("tap");
  auto seg = shm::Segment::create(n, kMagic, kVersion, sizeof(Layout));
  auto& ring = seg.as<Layout>().ring;
  ring.init(OverflowPolicy::kOverwriteOldest);
  seg.mark_ready();
  auto* res = static_cast<TapResult*>(::mmap(nullptr, sizeof(TapResult), PROT_READ | PROT_WRITE,
                                             MAP_SHARED | MAP_ANONYMOUS, -1, 0));
  ASSERT_NE(res, MAP_FAILED);
  *res = TapResult{};
  int ready[2];
  ASSERT_EQ(::pipe(ready), 0);

  Child tap_child([&] {
    ::close(ready[0]);
    auto s = shm::Segment::open(n, kMagic, kVersion, sizeof(Layout));
    shm::RingTap<StressMsg, Cap> tap(s.as<Layout>().ring);
    char c = 1;
    if (::write(ready[1], &c, 1) != 1) return 3;
    Tally t;
    StressMsg m{};
    std::minstd_rand lcg(777);
    // Wait until the producer has lapped us at least twice, then read slowly until it is done.
    while (s.as<Layout>().ring.stats().pushed < 3 * Cap) shm::detail::cpu_relax();
    for (;;) {
      if (tap.read(m)) {
        t.take(m);
        spin(static_cast<unsigned>(lcg() % (tap_delay + 1)));
        continue;
      }
      if (s.as<Layout>().ring.stats().pushed >= kMessages) {
        while (tap.read(m)) t.take(m);
        break;
      }
      shm::detail::cpu_relax();
    }
    *res = {t.received, t.gaps, t.invalid, t.backwards, t.next, tap.lost(), tap.read_count()};
    return 0;
  });
  ::close(ready[1]);
  char c = 0;
  ASSERT_EQ(::read(ready[0], &c, 1), 1) << "tap died before it started";
  ::close(ready[0]);

  shm::RingConsumer<StressMsg, Cap> consumer(ring);
  Child producer([&] {
    auto s = shm::Segment::open(n, kMagic, kVersion, sizeof(Layout));
    auto& r = s.as<Layout>().ring;
    if (!r.try_claim_producer(static_cast<std::int32_t>(::getpid()))) return 2;
    shm::RingProducer<StressMsg, Cap> p(r);
    for (std::uint64_t seq = 0; seq < kMessages; ++seq) p.push(make_msg(seq));
    return 0;
  });
  Tally tally;
  StressMsg m{};
  for (;;) {
    if (consumer.pop(m)) {
      tally.take(m);
    } else if (producer.exited()) {
      while (consumer.pop(m)) tally.take(m);
      break;
    }
  }
  ASSERT_EQ(producer.result(), 0);
  ASSERT_EQ(tap_child.result(), 0);
  const auto st = ring.stats();
  // The consumer's accounting is exact, with the tap reading beside it.
  EXPECT_EQ(st.pushed, kMessages);
  EXPECT_EQ(st.popped, tally.received);
  EXPECT_EQ(st.popped + st.overwritten, kMessages);
  EXPECT_EQ(tally.gaps, consumer.lost());
  EXPECT_EQ(tally.invalid, 0u);
  // The tap: lapped, every loss counted exactly, nothing torn, nothing out of order.
  EXPECT_GT(res->lost, 0u) << "the tap was never lapped: the test did not test lapping";
  EXPECT_EQ(res->gaps, res->lost);
  EXPECT_EQ(res->received, res->read_count);
  EXPECT_EQ(res->received + res->lost, kMessages);  // it started at message 0
  EXPECT_EQ(res->next, kMessages);
  EXPECT_EQ(res->invalid, 0u);
  EXPECT_EQ(res->backwards, 0u);
  std::printf("tap (cap %zu, delay %u): read %llu, lost %llu; consumer popped %llu, lost %llu\n",
              Cap, tap_delay, static_cast<unsigned long long>(res->received),
              static_cast<unsigned long long>(res->lost),
              static_cast<unsigned long long>(st.popped),
              static_cast<unsigned long long>(st.overwritten));
  ::munmap(res, sizeof(TapResult));
  shm::Segment::unlink(n);
}

TEST(RingTapCrossProcess, LappedTapBesideAConsumerCountsExactly) {
  run_tap_beside_consumer<16>(256);
  run_tap_beside_consumer<1024>(2048);
}

}  // namespace
