// drivesim::shm::SpscRing against boost::lockfree::spsc_queue, same 272-byte message, same
// capacity (both hold kCap messages), side by side:
//   PushPop/*       push+pop in one thread (no contention: the cost of the code path)
//   CrossThread/*   producer thread -> consumer thread throughput, pinned to different CPUs
//   LatencyXProc/*  one-way latency between two PROCESSES (fork): the producer stamps
//                   CLOCK_MONOTONIC, the consumer busy-polls and records now - stamp;
//                   p50/p99/p99.9/max are reported as counters [ns].
// Both queues live in a MAP_SHARED mapping. boost's spsc_queue with a compile-time capacity
// keeps its buffer and indices inline (no pointers), so placed in the shared mapping it works
// across fork(); boost does not document that use, we rely on the 1.74 layout.
//
// Run: build/bin/shm_ring_bench   (about 10 s; figures and ratios in docs/shm.md)

#include <benchmark/benchmark.h>
#include <pthread.h>
#include <sched.h>
#include <sys/mman.h>
#include <sys/wait.h>
#include <time.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <boost/lockfree/spsc_queue.hpp>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <map>
#include <new>
#include <string>
#include <thread>
#include <vector>

#include "drivesim/shm/messages.hpp"
#include "drivesim/shm/spsc_ring.hpp"

namespace shm = drivesim::shm;

namespace {

struct Msg {
  std::int64_t stamp_ns;  // producer's CLOCK_MONOTONIC at push [ns]
  std::uint64_t seq;
  std::uint64_t payload[68];
};
static_assert(sizeof(Msg) == sizeof(shm::TelemetrySample));

constexpr std::size_t kCap = 1024;
using DsRing = shm::SpscRing<Msg, kCap>;
using BoostQueue = boost::lockfree::spsc_queue<Msg, boost::lockfree::capacity<kCap>>;

std::int64_t now_ns() noexcept {
  timespec ts{};
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return static_cast<std::int64_t>(ts.tv_sec) * 1'000'000'000 + ts.tv_nsec;
}

// Pins the calling thread; a no-op on a single-CPU machine.
void pin_to(unsigned cpu) {
  if (std::thread::hardware_concurrency() < 2) return;
  cpu_set_t set;
  CPU_ZERO(&set);
  CPU_SET(cpu, &set);
  pthread_setaffinity_np(pthread_self(), sizeof set, &set);
}
void unpin() {
  cpu_set_t set;
  CPU_ZERO(&set);
  for (unsigned c = 0; c < std::thread::hardware_concurrency(); ++c) CPU_SET(c, &set);
  pthread_setaffinity_np(pthread_self(), sizeof set, &set);
}

// Shared, zeroed, page-aligned memory holding both queues and the latency handshake.
struct Shared {
  DsRing ds;
  alignas(64) std::atomic<std::uint64_t> acked;  // latency runs: messages the consumer took
  alignas(64) BoostQueue boost;
};

Shared* map_shared(shm::OverflowPolicy policy) {
  void* p =
      mmap(nullptr, sizeof(Shared), PROT_READ | PROT_WRITE, MAP_SHARED | MAP_ANONYMOUS, -1, 0);
  if (p == MAP_FAILED) {
    std::perror("mmap");
    std::abort();
  }
  auto* s = static_cast<Shared*>(p);
  s->ds.init(policy);
  s->acked.store(0);
  new (&s->boost) BoostQueue();
  return s;
}
void unmap_shared(Shared* s) {
  s->boost.~BoostQueue();
  munmap(s, sizeof(Shared));
}

// The two queues behind one interface. Handles are made in the process that uses them.
template <shm::OverflowPolicy P>
struct Drivesim {
  static constexpr shm::OverflowPolicy kPolicy = P;
  struct Producer {
    explicit Producer(Shared& s) : p(s.ds) {}
    bool push(const Msg& m) noexcept { return p.push(m); }
    shm::RingProducer<Msg, kCap> p;
  };
  struct Consumer {
    explicit Consumer(Shared& s) : c(s.ds) {}
    bool pop(Msg& m) noexcept { return c.pop(m); }
    shm::RingConsumer<Msg, kCap> c;
  };
};
struct Boost {
  static constexpr shm::OverflowPolicy kPolicy = shm::OverflowPolicy::kDropNewest;
  struct Producer {
    explicit Producer(Shared& s) : q(s.boost) {}
    bool push(const Msg& m) noexcept { return q.push(m); }
    BoostQueue& q;
  };
  struct Consumer {
    explicit Consumer(Shared& s) : q(s.boost) {}
    bool pop(Msg& m) noexcept { return q.pop(m); }
    BoostQueue& q;
  };
};
using DsDrop = Drivesim<shm::OverflowPolicy::kDropNewest>;
using DsOverwrite = Drivesim<shm::OverflowPolicy::kOverwriteOldest>;

Msg make_msg(std::uint64_t seq) {
  Msg m{};
  m.seq = seq;
  for (std::size_t i = 0; i < 32; ++i) m.payload[i] = seq + i;
  return m;
}

// ------------------------------------------------------------------ one thread

template <class Q>
void BM_PushPop(benchmark::State& state) {
  Shared* s = map_shared(Q::kPolicy);
  {
    typename Q::Producer p(*s);
    typename Q::Consumer c(*s);
    Msg in = make_msg(1);
    Msg out{};
    for (auto _ : state) {
      in.seq++;
      benchmark::DoNotOptimize(p.push(in));
      benchmark::DoNotOptimize(c.pop(out));
      benchmark::ClobberMemory();
    }
    if (out.seq != in.seq) state.SkipWithError("lost a message");
    state.SetItemsProcessed(static_cast<std::int64_t>(state.iterations()));
    state.SetBytesProcessed(state.iterations() * static_cast<std::int64_t>(sizeof(Msg)));
  }
  unmap_shared(s);
}

// ------------------------------------------------------------------ two threads

// The benchmark thread (CPU 0) is the consumer, one pop per iteration; a producer thread
// (CPU 1) pushes exactly as many messages, retrying while the queue is full.
template <class Q>
void BM_CrossThread(benchmark::State& state) {
  static_assert(Q::kPolicy == shm::OverflowPolicy::kDropNewest, "lossless transfer only");
  Shared* s = map_shared(Q::kPolicy);
  const auto total = static_cast<std::uint64_t>(state.max_iterations);
  std::atomic<bool> go{false};
  std::uint64_t bad = 0;
  {
    typename Q::Consumer c(*s);
    std::thread producer([&] {
      pin_to(1u);
      typename Q::Producer p(*s);
      Msg m = make_msg(0);
      while (!go.load(std::memory_order_acquire)) {
      }
      for (std::uint64_t i = 0; i < total; ++i) {
        m.seq = i;
        while (!p.push(m)) {
        }
      }
    });
    pin_to(0u);
    Msg out{};
    std::uint64_t expect = 0;
    go.store(true, std::memory_order_release);
    for (auto _ : state) {
      while (!c.pop(out)) {
      }
      bad += out.seq != expect++ ? 1u : 0u;
    }
    producer.join();
    unpin();
  }
  if (bad != 0) state.SkipWithError("out-of-order message");
  state.SetItemsProcessed(static_cast<std::int64_t>(state.iterations()));
  state.SetBytesProcessed(state.iterations() * static_cast<std::int64_t>(sizeof(Msg)));
  unmap_shared(s);
}

// ------------------------------------------------------------------ two processes

constexpr std::uint64_t kLatencySamples = 50'000;  // per repetition

// One message in flight at a time: the producer sends the next one only after the consumer took
// the previous one, plus a short pause, so this is transfer latency, not queueing delay.
template <class Q>
void BM_Latency(benchmark::State& state) {
  Shared* s = map_shared(Q::kPolicy);
  std::vector<std::int64_t> lat(kLatencySamples);
  for (auto _ : state) {
    s->acked.store(0);
    const pid_t child = fork();
    if (child == 0) {
      pin_to(1u);
      typename Q::Producer p(*s);
      Msg m = make_msg(0);
      for (std::uint64_t i = 0; i < kLatencySamples; ++i) {
        while (s->acked.load(std::memory_order_acquire) < i) {
        }
        const std::int64_t until = now_ns() + 500;  // let the consumer settle into polling
        while (now_ns() < until) {
        }
        m.seq = i;
        m.stamp_ns = now_ns();
        while (!p.push(m)) {
        }
      }
      _exit(0);
    }
    pin_to(0u);
    typename Q::Consumer c(*s);
    Msg out{};
    for (std::uint64_t i = 0; i < kLatencySamples; ++i) {
      while (!c.pop(out)) {
      }
      lat[i] = now_ns() - out.stamp_ns;
      s->acked.store(i + 1, std::memory_order_release);
    }
    int status = 0;
    waitpid(child, &status, 0);
    unpin();
    if (!WIFEXITED(status) || WEXITSTATUS(status) != 0) state.SkipWithError("producer failed");
  }
  std::sort(lat.begin(), lat.end());
  auto pct = [&](double p) {
    return static_cast<double>(lat[static_cast<std::size_t>(p * (kLatencySamples - 1))]);
  };
  state.counters["p50_ns"] = pct(0.50);
  state.counters["p99_ns"] = pct(0.99);
  state.counters["p999_ns"] = pct(0.999);
  state.counters["max_ns"] = static_cast<double>(lat.back());
  state.counters["samples"] = static_cast<double>(kLatencySamples);
  unmap_shared(s);
}

// Every benchmark runs kReps repetitions and the repetitions of all benchmarks are randomly
// interleaved, so drivesim and boost see the same (noisy, virtualised) machine.
constexpr int kReps = 7;
constexpr double kMinTime = 0.2;                // s per single-thread repetition
constexpr std::int64_t kTransfers = 2'000'000;  // messages per cross-thread repetition

BENCHMARK(BM_PushPop<DsDrop>)->Name("PushPop/drivesim_drop_newest")->MinTime(kMinTime);
BENCHMARK(BM_PushPop<DsOverwrite>)->Name("PushPop/drivesim_overwrite_oldest")->MinTime(kMinTime);
BENCHMARK(BM_PushPop<Boost>)->Name("PushPop/boost_spsc_queue")->MinTime(kMinTime);
BENCHMARK(BM_CrossThread<DsDrop>)
    ->Name("CrossThread/drivesim_drop_newest")
    ->Iterations(kTransfers)
    ->UseRealTime();
BENCHMARK(BM_CrossThread<Boost>)
    ->Name("CrossThread/boost_spsc_queue")
    ->Iterations(kTransfers)
    ->UseRealTime();
BENCHMARK(BM_Latency<DsDrop>)
    ->Name("LatencyXProc/drivesim_drop_newest")
    ->Iterations(1)
    ->UseRealTime()
    ->Unit(benchmark::kMillisecond);
BENCHMARK(BM_Latency<DsOverwrite>)
    ->Name("LatencyXProc/drivesim_overwrite_oldest")
    ->Iterations(1)
    ->UseRealTime()
    ->Unit(benchmark::kMillisecond);
BENCHMARK(BM_Latency<Boost>)
    ->Name("LatencyXProc/boost_spsc_queue")
    ->Iterations(1)
    ->UseRealTime()
    ->Unit(benchmark::kMillisecond);

// Console output as usual, plus the medians kept for the drivesim/boost summary.
class SummaryReporter : public benchmark::ConsoleReporter {
 public:
  explicit SummaryReporter(OutputOptions o) : ConsoleReporter(o) {}
  struct Median {
    double ns_per_item = NAN;  // real time per iteration [ns]
    double p50 = NAN, p99 = NAN;
  };
  void ReportRuns(const std::vector<Run>& runs) override {
    ConsoleReporter::ReportRuns(runs);
    for (const auto& r : runs) {
      if (r.run_type != Run::RT_Aggregate || r.aggregate_name != "median") continue;
      Median m;
      const double to_ns = r.time_unit == benchmark::kMillisecond ? 1e6 : 1.0;
      m.ns_per_item = r.GetAdjustedRealTime() * to_ns;
      if (auto it = r.counters.find("p50_ns"); it != r.counters.end()) m.p50 = it->second;
      if (auto it = r.counters.find("p99_ns"); it != r.counters.end()) m.p99 = it->second;
      medians[r.run_name.function_name] = m;
    }
  }
  std::map<std::string, Median> medians;
};

void print_summary(const SummaryReporter& rep) {
  auto get = [&](const std::string& n) {
    auto it = rep.medians.find(n);
    return it == rep.medians.end() ? SummaryReporter::Median{} : it->second;
  };
  std::printf(
      "\nSummary: medians of %d interleaved repetitions, ratio = drivesim / boost "
      "(below 1: drivesim faster)\n",
      kReps);
  const auto pb = get("PushPop/boost_spsc_queue");
  for (const char* v : {"drop_newest", "overwrite_oldest"}) {
    const auto d = get(std::string("PushPop/drivesim_") + v);
    std::printf("  push+pop, 1 thread [ns/msg]     drivesim %-16s %7.1f  boost %7.1f  ratio %.2f\n",
                v, d.ns_per_item, pb.ns_per_item, d.ns_per_item / pb.ns_per_item);
  }
  const auto cb = get("CrossThread/boost_spsc_queue");
  const auto cd = get("CrossThread/drivesim_drop_newest");
  std::printf("  cross-thread [ns/msg]           drivesim %-16s %7.1f  boost %7.1f  ratio %.2f\n",
              "drop_newest", cd.ns_per_item, cb.ns_per_item, cd.ns_per_item / cb.ns_per_item);
  const auto lb = get("LatencyXProc/boost_spsc_queue");
  for (const char* v : {"drop_newest", "overwrite_oldest"}) {
    const auto d = get(std::string("LatencyXProc/drivesim_") + v);
    std::printf("  cross-process latency p50 [ns]  drivesim %-16s %7.0f  boost %7.0f  ratio %.2f\n",
                v, d.p50, lb.p50, d.p50 / lb.p50);
    std::printf("  cross-process latency p99 [ns]  drivesim %-16s %7.0f  boost %7.0f  ratio %.2f\n",
                v, d.p99, lb.p99, d.p99 / lb.p99);
  }
}

}  // namespace

int main(int argc, char** argv) {
  // Defaults that the command line may override (later flags win).
  std::vector<char*> args(argv, argv + argc);
  std::string reps = "--benchmark_repetitions=" + std::to_string(kReps);
  std::string interleave = "--benchmark_enable_random_interleaving=true";
  std::string aggregates = "--benchmark_report_aggregates_only=true";
  args.insert(args.begin() + 1, {reps.data(), interleave.data(), aggregates.data()});
  int n = static_cast<int>(args.size());
  benchmark::Initialize(&n, args.data());
  if (benchmark::ReportUnrecognizedArguments(n, args.data())) return 1;
  SummaryReporter reporter(isatty(STDOUT_FILENO) != 0 ? benchmark::ConsoleReporter::OO_Defaults
                                                      : benchmark::ConsoleReporter::OO_Tabular);
  benchmark::RunSpecifiedBenchmarks(&reporter);
  print_summary(reporter);
  benchmark::Shutdown();
  return 0;
}
