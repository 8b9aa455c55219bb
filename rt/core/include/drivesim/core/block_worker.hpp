#pragma once
// A second thread that consumes items in submission order, handed over in blocks so the lock is
// taken once per block rather than per item; a bounded pool of blocks holds the submitter back
// when the consumer falls behind (memory stays bounded, nothing is dropped). For batch runs
// (run_batch's motion halves); not rt-safe.

#include <condition_variable>
#include <cstddef>
#include <deque>
#include <exception>
#include <functional>
#include <mutex>
#include <thread>
#include <utility>
#include <vector>

namespace drivesim::core {

template <class T>
class BlockWorker {
 public:
  // `consume` runs on the worker thread for every item, in order; an exception it throws stops
  // the consuming and is rethrown by the next submit() or by finish().
  BlockWorker(std::size_t block_items, std::size_t blocks, std::function<void(const T&)> consume)
      : block_items_(block_items), pool_(blocks), consume_(std::move(consume)) {
    for (auto& slot : pool_) {
      slot.items.reserve(block_items_);
      free_.push_back(&slot.items);
    }
    fill_ = take_free();
    thread_ = std::thread([this] { run(); });
  }
  ~BlockWorker() {
    try {
      finish();
    } catch (...) {  // reported by finish() on the normal path
    }
  }
  BlockWorker(const BlockWorker&) = delete;
  BlockWorker& operator=(const BlockWorker&) = delete;

  void submit(const T& item) {
    fill_->push_back(item);
    if (fill_->size() == block_items_) {
      hand_over(fill_);
      fill_ = take_free();
    }
  }
  // Consumes what is left and joins the thread; rethrows the consumer's error, if any.
  void finish() {
    if (!thread_.joinable()) return;
    if (fill_ && !fill_->empty()) hand_over(fill_);
    fill_ = nullptr;
    {
      std::lock_guard lk(mu_);
      done_ = true;
    }
    cv_.notify_all();
    thread_.join();
    if (error_) std::rethrow_exception(error_);
  }

 private:
  using Block = std::vector<T>;

  Block* take_free() {
    std::unique_lock lk(mu_);
    cv_.wait(lk, [&] { return !free_.empty() || error_; });
    if (error_) std::rethrow_exception(error_);
    Block* b = free_.back();
    free_.pop_back();
    return b;
  }
  void hand_over(Block* b) {
    {
      std::lock_guard lk(mu_);
      full_.push_back(b);
    }
    cv_.notify_all();
  }
  void run() {
    for (;;) {
      Block* b = nullptr;
      {
        std::unique_lock lk(mu_);
        cv_.wait(lk, [&] { return !full_.empty() || done_; });
        if (full_.empty()) return;  // done and drained
        b = full_.front();
        full_.pop_front();
      }
      try {
        if (!error_)
          for (const T& item : *b) consume_(item);
      } catch (...) {
        std::lock_guard lk(mu_);
        error_ = std::current_exception();
      }
      b->clear();
      {
        std::lock_guard lk(mu_);
        free_.push_back(b);
      }
      cv_.notify_all();
    }
  }

  // Each block's vector on a cache line of its own: the submitter appends to one (its size
  // changes with every item) while the worker reads and clears another.
  struct alignas(64) PoolSlot {
    Block items;
  };

  const std::size_t block_items_;
  std::vector<PoolSlot> pool_;
  std::function<void(const T&)> consume_;
  std::vector<Block*> free_;
  std::deque<Block*> full_;
  Block* fill_ = nullptr;
  std::mutex mu_;
  std::condition_variable cv_;
  bool done_ = false;
  std::exception_ptr error_;  // set by the worker, read under mu_ or after join
  std::thread thread_;
};

}  // namespace drivesim::core
