// core::BlockWorker: every item consumed once and in order, and a consumer's error back to the
// submitter.

#include "drivesim/core/block_worker.hpp"

#include <gtest/gtest.h>

#include <cstdint>
#include <stdexcept>
#include <vector>

namespace {

using drivesim::core::BlockWorker;

TEST(BlockWorker, ConsumesEveryItemOnceInOrder) {
  std::vector<int> seen;
  {
    // 1000 items through 3 blocks of 7: the submitter waits for free blocks many times, and the
    // last block is partial.
    BlockWorker<int> w(7, 3, [&](const int& i) { seen.push_back(i); });
    for (int i = 0; i < 1000; ++i) w.submit(i);
    w.finish();
  }
  ASSERT_EQ(seen.size(), 1000u);
  for (int i = 0; i < 1000; ++i) ASSERT_EQ(seen[static_cast<std::size_t>(i)], i);
}

TEST(BlockWorker, AConsumersErrorReachesTheSubmitter) {
  BlockWorker<int> w(4, 2, [](const int& i) {
    if (i == 10) throw std::runtime_error("disk full");
  });
  bool thrown = false;
  try {
    for (int i = 0; i < 100000; ++i) w.submit(i);
    w.finish();
  } catch (const std::runtime_error& e) {
    thrown = true;
    EXPECT_STREQ(e.what(), "disk full");
  }
  EXPECT_TRUE(thrown);
}

}  // namespace
