#pragma once
// A writer and a reader for MCAP files (https://mcap.dev/spec, major version 0), written to the
// published specification: header, schemas, channels, messages in zstd-compressed chunks with a
// message index per channel after each chunk, metadata, data end with the data section's CRC, and
// a summary (schemas, channels, statistics, chunk and metadata indexes, summary offsets) with its
// CRC in the footer. CRCs are zlib's crc32 (the spec's CRC-32), compression is libzstd.
// Not rt-safe: file I/O and allocation throughout.

#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <functional>
#include <map>
#include <stdexcept>
#include <string>
#include <string_view>
#include <vector>

namespace drivesim::recorder::mcap {

inline constexpr unsigned char kMagic[8] = {0x89, 'M', 'C', 'A', 'P', 0x30, '\r', '\n'};

enum class Op : std::uint8_t {
  kHeader = 0x01,
  kFooter = 0x02,
  kSchema = 0x03,
  kChannel = 0x04,
  kMessage = 0x05,
  kChunk = 0x06,
  kMessageIndex = 0x07,
  kChunkIndex = 0x08,
  kAttachment = 0x09,
  kAttachmentIndex = 0x0A,
  kStatistics = 0x0B,
  kMetadata = 0x0C,
  kMetadataIndex = 0x0D,
  kSummaryOffset = 0x0E,
  kDataEnd = 0x0F,
};

using StringMap = std::map<std::string, std::string>;

struct Schema {
  std::uint16_t id = 0;
  std::string name, encoding, data;
};

struct Channel {
  std::uint16_t id = 0;
  std::uint16_t schema_id = 0;
  std::string topic, message_encoding;
  StringMap metadata;
};

struct Metadata {
  std::string name;
  StringMap metadata;
};

struct Statistics {
  std::uint64_t message_count = 0;
  std::uint16_t schema_count = 0;
  std::uint32_t channel_count = 0;
  std::uint32_t attachment_count = 0;
  std::uint32_t metadata_count = 0;
  std::uint32_t chunk_count = 0;
  std::uint64_t message_start_time = 0;  // [ns]
  std::uint64_t message_end_time = 0;    // [ns]
  std::map<std::uint16_t, std::uint64_t> channel_message_counts;
};

struct ChunkIndex {
  std::uint64_t message_start_time = 0, message_end_time = 0;
  std::uint64_t chunk_start_offset = 0, chunk_length = 0;
  std::map<std::uint16_t, std::uint64_t> message_index_offsets;
  std::uint64_t message_index_length = 0;
  std::string compression;
  std::uint64_t compressed_size = 0, uncompressed_size = 0;
};

struct MessageView {
  std::uint16_t channel_id;
  std::uint32_t sequence;
  std::uint64_t log_time;      // [ns]
  std::uint64_t publish_time;  // [ns]
  std::string_view data;       // valid only during the callback
};

class Error : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

// Writes one file. Schemas, channels and metadata go straight to the data section (outside any
// chunk, so a streaming reader of a truncated file meets them first); messages are buffered
// into a chunk that is compressed, written with its message indexes and fdatasync'ed by
// close_chunk(), which write_message() calls itself once the chunk spans max_chunk_span_ns of
// log time or holds max_chunk_bytes. A crash therefore loses at most the open chunk.
class Writer {
 public:
  struct Options {
    std::string profile;  // "" : no well-known profile
    std::string library = "drivesim";
    std::string compression = "zstd";  // "zstd" or "" (none)
    int zstd_level = 3;
    std::uint64_t max_chunk_span_ns = 500'000'000;  // log time per chunk [ns]
    std::size_t max_chunk_bytes = 8u << 20;         // uncompressed
    bool sync = true;                               // fdatasync after every chunk
  };

  // Creates (truncates) `file` and writes the magic and header. Throws Error.
  Writer(const std::filesystem::path& file, Options options);
  ~Writer();  // closes the file properly if close() was not called (errors are swallowed)
  Writer(const Writer&) = delete;
  Writer& operator=(const Writer&) = delete;

  std::uint16_t add_schema(const std::string& name, const std::string& encoding,
                           const std::string& data);
  std::uint16_t add_channel(std::uint16_t schema_id, const std::string& topic,
                            const std::string& message_encoding, const StringMap& metadata = {});
  void write_metadata(const std::string& name, const StringMap& metadata);
  void write_message(std::uint16_t channel_id, std::uint32_t sequence, std::uint64_t log_time_ns,
                     std::uint64_t publish_time_ns, std::string_view data);
  void close_chunk();  // writes and syncs the open chunk, if it has any message
  void close();        // last chunk, data end, summary, footer, magic; sync; close the fd

  const Statistics& statistics() const noexcept { return stats_; }
  std::uint64_t bytes_written() const noexcept { return offset_; }
  bool open() const noexcept { return fd_ >= 0; }
  bool chunk_empty() const noexcept { return chunk_.empty(); }  // nothing waiting to be written

 private:
  void write_raw(const void* p, std::size_t n);  // to the file, counting offset and data CRC
  void write_record(Op op, const std::string& body);

  std::filesystem::path path_;
  Options opt_;
  int fd_ = -1;
  std::uint64_t offset_ = 0;
  unsigned long data_crc_ = 0;
  bool in_data_ = true;
  std::vector<Schema> schemas_;
  std::vector<Channel> channels_;
  std::vector<std::pair<std::string, std::pair<std::uint64_t, std::uint64_t>>> metadata_index_;
  std::vector<ChunkIndex> chunk_indexes_;
  Statistics stats_;
  // The open chunk.
  std::string chunk_;  // uncompressed records
  std::uint64_t chunk_start_ = 0, chunk_end_ = 0;
  std::map<std::uint16_t, std::vector<std::pair<std::uint64_t, std::uint64_t>>> chunk_index_;
  void* zctx_ = nullptr;  // ZSTD_CCtx
};

// Reads one file: the summary when the file is complete, else (or when asked) every chunk in
// order from the start, stopping at the first truncated or corrupt record with a clear error
// that says how far it got. The file is mapped, not read into memory.
class Reader {
 public:
  struct Progress {
    std::uint64_t bytes_ok = 0;       // offset just past the last record that read back whole
    std::uint64_t chunks = 0;         // chunks read and checked (CRC)
    std::uint64_t messages = 0;       // messages delivered
    std::uint64_t last_log_time = 0;  // of the last message delivered [ns]
  };

  explicit Reader(const std::filesystem::path& file);  // throws Error (cannot open, not MCAP)
  ~Reader();
  Reader(const Reader&) = delete;
  Reader& operator=(const Reader&) = delete;

  // True when the footer, summary and trailing magic are present and the summary CRC matches.
  bool complete() const noexcept { return complete_; }
  const std::string& incomplete_reason() const noexcept { return incomplete_reason_; }
  const std::string& profile() const noexcept { return profile_; }
  const std::string& library() const noexcept { return library_; }
  std::uint64_t size() const noexcept { return size_; }

  // Every message in file order. Schemas, channels and metadata met on the way are collected
  // (a complete file has them from the summary already). Returns "" when the whole file read
  // back, else the error (file:offset: what), and `progress` says how far it got either way.
  std::string read(const std::function<void(const MessageView&)>& on_message, Progress& progress);

  const std::map<std::uint16_t, Schema>& schemas() const noexcept { return schemas_; }
  const std::map<std::uint16_t, Channel>& channels() const noexcept { return channels_; }
  const std::vector<Metadata>& metadata() const noexcept { return metadata_; }
  const Statistics* statistics() const noexcept { return has_stats_ ? &stats_ : nullptr; }
  const std::vector<ChunkIndex>& chunk_indexes() const noexcept { return chunk_indexes_; }
  bool data_crc_ok() const noexcept { return data_crc_ok_; }  // after read() of a complete file

 private:
  void read_summary();
  std::string error_at(std::uint64_t off, const std::string& what) const;

  std::filesystem::path path_;
  int fd_ = -1;
  const unsigned char* base_ = nullptr;
  std::uint64_t size_ = 0;
  bool complete_ = false;
  std::string incomplete_reason_;
  std::string profile_, library_;
  std::uint64_t data_start_ = 0;  // just past the header
  std::uint64_t summary_start_ = 0;
  std::map<std::uint16_t, Schema> schemas_;
  std::map<std::uint16_t, Channel> channels_;
  std::vector<Metadata> metadata_;
  std::vector<ChunkIndex> chunk_indexes_;
  std::vector<std::uint64_t> metadata_offsets_;
  Statistics stats_;
  bool has_stats_ = false;
  bool data_crc_ok_ = false;
};

}  // namespace drivesim::recorder::mcap
