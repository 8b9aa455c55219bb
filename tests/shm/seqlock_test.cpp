// SeqlockSlot: never-written and busy states, bounded reads, and cross-process torn-read stress.
#include "drivesim/shm/seqlock.hpp"

#include <gtest/gtest.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <functional>
#include <random>
#include <string>

#include "drivesim/shm/messages.hpp"
#include "drivesim/shm/segment.hpp"

namespace drivesim::shm {
// Test-only access to the sequence word, to fake a writer that died mid-store.
struct SeqlockTestAccess {
  template <class T>
  static std::atomic<std::uint64_t>& seq(SeqlockSlot<T>& s) {
    return s.seq_;
  }
};
}  // namespace drivesim::shm

namespace shm = drivesim::shm;
using shm::ReadStatus;

namespace {

constexpr std::uint64_t kMagic = 0x4b434f4c51455344ull;  // "DSEQLOCK"
constexpr std::uint32_t kVersion = 1;

struct Record {  // the size of shm::TelemetrySample; every word derives from `value`
  std::uint64_t value;
  std::uint64_t words[69];
};
static_assert(sizeof(Record) == sizeof(shm::TelemetrySample));

Record make(std::uint64_t v) {
  Record r{};
  r.value = v;
  for (std::size_t i = 0; i < 69; ++i) r.words[i] = (v + 1) * 0x9e3779b97f4a7c15ull + i;
  return r;
}
bool valid(const Record& r) {
  for (std::size_t i = 0; i < 69; ++i) {
    if (r.words[i] != (r.value + 1) * 0x9e3779b97f4a7c15ull + i) return false;
  }
  return true;
}

struct Layout {
  shm::SegmentHeader header;
  shm::SeqlockSlot<Record> slot;
};

std::string unique_name(const char* tag) {
  static int counter = 0;
  return "/dst." + std::to_string(::getpid()) + "." + std::to_string(counter++) + "." + tag;
}

class Child {  // killed and reaped on scope exit if still running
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
  int result() {
    if (!reaped_ && ::waitpid(pid_, &status_, 0) == pid_) reaped_ = true;
    if (WIFEXITED(status_)) return WEXITSTATUS(status_);
    if (WIFSIGNALED(status_)) return -WTERMSIG(status_);
    return -1000;
  }

 private:
  pid_t pid_ = -1;
  bool reaped_ = false;
  int status_ = 0;
};

TEST(Seqlock, NeverWrittenUntilTheFirstStore) {
  shm::SeqlockSlot<Record> s;
  s.init();
  Record out = make(77);
  EXPECT_EQ(s.load(out), ReadStatus::kNeverWritten);
  EXPECT_EQ(out.value, 77u);  // untouched
  EXPECT_EQ(s.version(), 0u);
  s.store(make(1));
  ASSERT_EQ(s.load(out), ReadStatus::kOk);
  EXPECT_EQ(out.value, 1u);
  EXPECT_TRUE(valid(out));
  EXPECT_EQ(s.version(), 1u);
  s.store(make(2));
  s.store(make(3));
  ASSERT_EQ(s.load(out), ReadStatus::kOk);
  EXPECT_EQ(out.value, 3u);
  EXPECT_EQ(s.version(), 3u);
}

TEST(Seqlock, OddSizedPayloadRoundTrips) {
  struct Odd {
    char c[13];
  };
  shm::SeqlockSlot<Odd> s;
  s.init();
  Odd in{};
  for (int i = 0; i < 13; ++i) in.c[i] = static_cast<char>('a' + i);
  s.store(in);
  Odd out{};
  ASSERT_EQ(s.load(out), ReadStatus::kOk);
  EXPECT_EQ(std::string(out.c, 13), std::string(in.c, 13));
}

TEST(Seqlock, WriterDeadMidStoreGivesBusyWithinTheRetryBound) {
  shm::SeqlockSlot<Record> s;
  s.init();
  s.store(make(5));
  auto& seq = shm::SeqlockTestAccess::seq(s);
  seq.store(seq.load() + 1);  // as if the writer began a store and died
  for (int retries : {64, 1, 0, -3}) {
    Record out = make(99);
    EXPECT_EQ(s.load(out, retries), ReadStatus::kBusy) << retries;
    EXPECT_EQ(out.value, 99u);  // never handed out half a record
  }
  // A successor writer recovers the slot with its first store.
  s.store(make(6));
  Record out{};
  ASSERT_EQ(s.load(out), ReadStatus::kOk);
  EXPECT_EQ(out.value, 6u);
  EXPECT_EQ(shm::SeqlockTestAccess::seq(s).load() % 2, 0u);

  // Dead during the very first store: busy, not "never written".
  shm::SeqlockSlot<Record> t;
  t.init();
  shm::SeqlockTestAccess::seq(t).store(1);
  EXPECT_EQ(t.load(out, 8), ReadStatus::kBusy);
}

TEST(SeqlockCrossProcess, ReaderNeverSeesATornRecord) {
  const std::string n = unique_name("seq");
  auto seg = shm::Segment::create(n, kMagic, kVersion, sizeof(Layout));
  auto& slot = seg.as<Layout>().slot;
  slot.init();
  seg.mark_ready();
  constexpr std::uint64_t kStores = 2'000'000;

  Child writer([&] {
    auto s = shm::Segment::open(n, kMagic, kVersion, sizeof(Layout));
    auto& w = s.as<Layout>().slot;
    for (std::uint64_t v = 0; v < kStores; ++v) w.store(make(v));
    return 0;
  });

  std::uint64_t ok = 0;
  std::uint64_t busy = 0;
  std::uint64_t torn = 0;
  std::uint64_t backwards = 0;
  std::uint64_t last = 0;
  Record r{};
  for (std::uint64_t i = 0;; ++i) {
    switch (slot.load(r, 4)) {  // few retries: more kBusy, more reads overlapping writes
      case ReadStatus::kOk:
        ++ok;
        if (!valid(r)) ++torn;
        if (r.value < last) ++backwards;
        last = r.value;
        break;
      case ReadStatus::kBusy:
        ++busy;
        break;
      case ReadStatus::kNeverWritten:
        break;
    }
    if ((i & 0xff) == 0 && writer.exited()) break;
  }
  ASSERT_EQ(writer.result(), 0);
  EXPECT_EQ(torn, 0u);
  EXPECT_EQ(backwards, 0u);
  EXPECT_GT(ok, 0u);
  ASSERT_EQ(slot.load(r), ReadStatus::kOk);
  EXPECT_EQ(r.value, kStores - 1);
  EXPECT_TRUE(valid(r));
  EXPECT_EQ(slot.version(), kStores);
  std::printf("reads ok %llu, busy %llu\n", static_cast<unsigned long long>(ok),
              static_cast<unsigned long long>(busy));
  shm::Segment::unlink(n);
}

TEST(SeqlockCrossProcess, WriterKilledAtRandomNeverHangsAReader) {
  const std::string n = unique_name("seqkill");
  std::random_device rd;
  std::mt19937 rng(rd());
  int odd_seen = 0;
  for (int round = 0; round < 20; ++round) {
    auto seg = shm::Segment::create(n, kMagic, kVersion, sizeof(Layout));
    auto& slot = seg.as<Layout>().slot;
    slot.init();
    seg.mark_ready();
    Child writer([&] {
      auto& w = seg.as<Layout>().slot;  // the mapping inherited over fork
      for (std::uint64_t v = 0;; ++v) w.store(make(v));
      return 0;
    });
    const auto after = std::uniform_int_distribution<std::uint64_t>(1, 100000)(rng);
    while (slot.version() < after && !writer.exited()) shm::detail::cpu_relax();
    ::kill(writer.pid(), SIGKILL);
    ASSERT_EQ(writer.result(), -SIGKILL);

    const bool odd = shm::SeqlockTestAccess::seq(slot).load() % 2 == 1;
    odd_seen += odd ? 1 : 0;
    Record r = make(12345678);
    const ReadStatus st = slot.load(r);  // must return, whatever state the writer left
    if (odd) {
      EXPECT_EQ(st, ReadStatus::kBusy);
      EXPECT_EQ(r.value, 12345678u);
    } else {
      ASSERT_EQ(st, ReadStatus::kOk);
      EXPECT_TRUE(valid(r));
      EXPECT_EQ(r.value + 1, slot.version());
    }
    seg.mark_closed();
  }
  std::printf("writer died mid-store in %d of 20 rounds\n", odd_seen);
  shm::Segment::unlink(n);
}

}  // namespace
