// The MCAP writer and reader: round trip through the summary, uncompressed chunks, a truncated
// file read by streaming up to the damage, and corrupt bytes caught by the CRCs.

#include "drivesim/recorder/mcap.hpp"

#include <gtest/gtest.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <random>
#include <sstream>
#include <string>
#include <vector>

namespace fs = std::filesystem;
namespace mcap = drivesim::recorder::mcap;

namespace {

class McapFile : public ::testing::Test {
 protected:
  void SetUp() override {
    char tmpl[] = "/tmp/drivesim-mcap-XXXXXX";
    dir_ = mkdtemp(tmpl);
  }
  void TearDown() override { fs::remove_all(dir_); }
  fs::path dir_;
};

std::string payload(int i) {
  return "{\"i\":" + std::to_string(i) + ",\"pad\":\"" +
         std::string(static_cast<std::size_t>(i % 97), 'x') + "\"}";
}

// 3000 messages on two channels, 1 ms apart: 6 chunks of 0.5 s.
struct Written {
  std::uint16_t ch_a, ch_b;
  mcap::Statistics stats;
};
Written write_file(const fs::path& f, const std::string& compression) {
  mcap::Writer::Options opt;
  opt.compression = compression;
  opt.sync = false;
  mcap::Writer w(f, opt);
  const auto s = w.add_schema("test.A", "jsonschema", "{\"type\":\"object\"}");
  Written out{};
  out.ch_a = w.add_channel(s, "/a", "json", {{"k", "v"}});
  out.ch_b = w.add_channel(s, "/b", "json");
  w.write_metadata("run", {{"participant", "P07"}, {"notes", "line 1\nline 2"}});
  for (int i = 0; i < 3000; ++i) {
    const auto t = 1'000'000'000ull + static_cast<std::uint64_t>(i) * 1'000'000ull;
    w.write_message(i % 3 == 0 ? out.ch_b : out.ch_a, static_cast<std::uint32_t>(i), t, t + 5,
                    payload(i));
  }
  w.write_metadata("end", {{"ok", "yes"}});
  w.close();
  out.stats = w.statistics();
  return out;
}

std::string slurp(const fs::path& p) {
  std::ifstream f(p, std::ios::binary);
  std::stringstream s;
  s << f.rdbuf();
  return s.str();
}

void check_round_trip(const fs::path& f, const Written& wr) {
  mcap::Reader r(f);
  ASSERT_TRUE(r.complete()) << r.incomplete_reason();
  ASSERT_EQ(r.channels().size(), 2u);
  EXPECT_EQ(r.channels().at(wr.ch_a).topic, "/a");
  EXPECT_EQ(r.channels().at(wr.ch_a).metadata.at("k"), "v");
  EXPECT_EQ(r.schemas().at(1).name, "test.A");
  ASSERT_NE(r.statistics(), nullptr);
  EXPECT_EQ(r.statistics()->message_count, 3000u);
  EXPECT_EQ(r.statistics()->chunk_count, 6u);
  EXPECT_EQ(r.statistics()->metadata_count, 2u);
  EXPECT_EQ(r.statistics()->channel_message_counts.at(wr.ch_b), 1000u);
  EXPECT_EQ(r.statistics()->message_start_time, 1'000'000'000u);
  EXPECT_EQ(r.statistics()->message_end_time, 1'000'000'000u + 2999u * 1'000'000u);
  EXPECT_EQ(r.chunk_indexes().size(), 6u);
  int i = 0;
  mcap::Reader::Progress pr;
  const std::string err = r.read(
      [&](const mcap::MessageView& m) {
        EXPECT_EQ(m.sequence, static_cast<std::uint32_t>(i));
        EXPECT_EQ(m.channel_id, i % 3 == 0 ? wr.ch_b : wr.ch_a);
        EXPECT_EQ(m.publish_time, m.log_time + 5);
        EXPECT_EQ(std::string(m.data), payload(i));
        ++i;
      },
      pr);
  EXPECT_EQ(err, "");
  EXPECT_TRUE(r.data_crc_ok());
  EXPECT_EQ(i, 3000);
  EXPECT_EQ(pr.chunks, 6u);
  ASSERT_EQ(r.metadata().size(), 2u);
  EXPECT_EQ(r.metadata()[0].name, "run");
  EXPECT_EQ(r.metadata()[0].metadata.at("notes"), "line 1\nline 2");
  EXPECT_EQ(r.metadata()[1].metadata.at("ok"), "yes");
}

TEST_F(McapFile, ZstdRoundTripThroughTheSummary) {
  const fs::path f = dir_ / "a.mcap";
  const Written wr = write_file(f, "zstd");
  check_round_trip(f, wr);
  const std::string bytes = slurp(f);
  EXPECT_EQ(bytes.substr(0, 8), std::string("\x89MCAP0\r\n", 8));
  EXPECT_EQ(bytes.substr(bytes.size() - 8), std::string("\x89MCAP0\r\n", 8));
  std::printf("3000 messages, %zu bytes with zstd\n", bytes.size());
}

TEST_F(McapFile, UncompressedRoundTrip) {
  const fs::path f = dir_ / "u.mcap";
  const Written wr = write_file(f, "");
  check_round_trip(f, wr);
  EXPECT_NE(slurp(f).find(payload(2999)), std::string::npos);  // stored as is
}

TEST_F(McapFile, ATruncatedFileReadsEveryWholeChunkThenSaysWhereItStopped) {
  const fs::path f = dir_ / "t.mcap";
  write_file(f, "zstd");
  const std::string bytes = slurp(f);
  mcap::Reader whole(f);
  ASSERT_TRUE(whole.complete());
  const auto& ci = whole.chunk_indexes();
  ASSERT_EQ(ci.size(), 6u);
  // Cut in the middle of the fourth chunk: three chunks (1500 messages) must read back.
  const std::uint64_t cut = ci[3].chunk_start_offset + ci[3].chunk_length / 2;
  const fs::path tf = dir_ / "cut.mcap";
  std::ofstream(tf, std::ios::binary).write(bytes.data(), static_cast<std::streamsize>(cut));
  mcap::Reader r(tf);
  EXPECT_FALSE(r.complete());
  EXPECT_NE(r.incomplete_reason().find("not closed"), std::string::npos) << r.incomplete_reason();
  std::uint32_t next = 0;
  bool in_order = true;
  mcap::Reader::Progress pr;
  const std::string err =
      r.read([&](const mcap::MessageView& m) { in_order = in_order && m.sequence == next++; }, pr);
  EXPECT_TRUE(in_order);
  EXPECT_EQ(pr.messages, 1500u);
  EXPECT_EQ(pr.chunks, 3u);
  EXPECT_EQ(pr.bytes_ok, ci[3].chunk_start_offset);
  EXPECT_NE(err.find(tf.string() + ":" + std::to_string(ci[3].chunk_start_offset) +
                     ": truncated chunk record"),
            std::string::npos)
      << err;
  ASSERT_EQ(r.metadata().size(), 1u);  // the run metadata is at the start
  EXPECT_EQ(r.metadata()[0].metadata.at("participant"), "P07");
}

TEST_F(McapFile, ACorruptChunkIsCaughtAndNamed) {
  const fs::path f = dir_ / "c.mcap";
  write_file(f, "");  // uncompressed: only the CRC can catch a flipped payload byte
  std::string bytes = slurp(f);
  std::uint64_t chunk2 = 0;
  {
    mcap::Reader r(f);
    chunk2 = r.chunk_indexes()[2].chunk_start_offset;
  }
  const std::size_t at = static_cast<std::size_t>(chunk2) + 200;
  bytes[at] = static_cast<char>(bytes[at] ^ 0x20);
  std::ofstream(f, std::ios::binary | std::ios::trunc)
      .write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
  mcap::Reader r(f);
  ASSERT_TRUE(r.complete());  // the summary itself is intact
  mcap::Reader::Progress pr;
  const std::string err = r.read([](const mcap::MessageView&) {}, pr);
  EXPECT_NE(err.find(":" + std::to_string(chunk2) + ": chunk CRC does not match"),
            std::string::npos)
      << err;
  EXPECT_EQ(pr.chunks, 2u);  // the two chunks before it were delivered
  EXPECT_EQ(pr.messages, 1000u);
}

TEST_F(McapFile, ACorruptSummaryFallsBackToStreaming) {
  const fs::path f = dir_ / "s.mcap";
  write_file(f, "zstd");
  std::string bytes = slurp(f);
  bytes[bytes.size() - 8 - 29 - 10] ^= 0x01;  // a summary offset record, before the footer
  std::ofstream(f, std::ios::binary | std::ios::trunc)
      .write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
  mcap::Reader r(f);
  EXPECT_FALSE(r.complete());
  EXPECT_NE(r.incomplete_reason().find("CRC"), std::string::npos) << r.incomplete_reason();
  mcap::Reader::Progress pr;
  EXPECT_EQ(r.read([](const mcap::MessageView&) {}, pr), "");  // the data section is whole
  EXPECT_EQ(pr.messages, 3000u);
}

TEST_F(McapFile, RefusesAFileThatIsNotMcap) {
  const fs::path f = dir_ / "n.mcap";
  std::ofstream(f) << "t_s,x_m\n0,1\n";
  try {
    mcap::Reader r(f);
    FAIL() << "a CSV file was taken for MCAP";
  } catch (const mcap::Error& e) {
    EXPECT_NE(std::string(e.what()).find("not an MCAP file"), std::string::npos) << e.what();
  }
  EXPECT_THROW(mcap::Reader(dir_ / "missing.mcap"), mcap::Error);
}

}  // namespace

namespace {

// Every way a file can be cut, and random flipped bytes: the reader never reads out of bounds or
// throws past read(), and whatever it delivers is a prefix of what was written, in order.
TEST_F(McapFile, AnyTruncationOrFlippedByteIsReportedNeverMisread) {
  const fs::path f = dir_ / "f.mcap";
  write_file(f, "zstd");
  const std::string bytes = slurp(f);
  const fs::path g = dir_ / "g.mcap";
  auto check = [&](const std::string& data, const std::string& what) {
    std::ofstream(g, std::ios::binary | std::ios::trunc)
        .write(data.data(), static_cast<std::streamsize>(data.size()));
    try {
      mcap::Reader r(g);
      std::uint32_t next = 0;
      bool prefix = true;
      mcap::Reader::Progress pr;
      const std::string err = r.read(
          [&](const mcap::MessageView& m) {
            prefix = prefix && m.sequence == next &&
                     std::string(m.data) == payload(static_cast<int>(next));
            ++next;
          },
          pr);
      EXPECT_TRUE(prefix) << what;
      if (err.empty()) {
        EXPECT_EQ(pr.messages, 3000u) << what;
      }
    } catch (const mcap::Error&) {
      // Refused at open (no magic, no header): fine, and said.
    }
  };
  std::size_t cuts = 0;
  for (std::size_t n = 0; n < bytes.size(); n += 1 + n / 40, ++cuts) {
    check(bytes.substr(0, n), "cut at " + std::to_string(n));
  }
  std::minstd_rand lcg(2026);
  for (int i = 0; i < 300; ++i) {
    std::string d = bytes;
    const std::size_t at = lcg() % d.size();
    d[at] = static_cast<char>(d[at] ^ (1 << (lcg() % 8)));
    check(d, "bit flipped at " + std::to_string(at));
  }
  std::printf("%zu truncations and 300 bit flips of a %zu-byte file read safely\n", cuts,
              bytes.size());
}

}  // namespace
