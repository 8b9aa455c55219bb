#include <fcntl.h>
#include <unistd.h>
#include <zlib.h>
#include <zstd.h>

#include <algorithm>
#include <cerrno>
#include <cstring>

#include "drivesim/recorder/mcap.hpp"
#include "mcap_io.hpp"

namespace drivesim::recorder::mcap {

using namespace detail;

namespace {
unsigned long crc_update(unsigned long crc, const void* p, std::size_t n) {
  const auto* b = static_cast<const Bytef*>(p);
  while (n > 0) {  // zlib's length is a uInt
    const auto step = static_cast<uInt>(std::min<std::size_t>(n, 1u << 30));
    crc = ::crc32(crc, b, step);
    b += step;
    n -= step;
  }
  return crc;
}
}  // namespace

Writer::Writer(const std::filesystem::path& file, Options options)
    : path_(file), opt_(std::move(options)) {
  if (opt_.compression != "zstd" && !opt_.compression.empty()) {
    throw Error("mcap: compression '" + opt_.compression + "' is not supported (zstd or none)");
  }
  fd_ = ::open(file.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
  if (fd_ < 0) throw Error(file.string() + ": cannot create: " + std::strerror(errno));
  data_crc_ = ::crc32(0L, Z_NULL, 0);
  if (opt_.compression == "zstd") {
    zctx_ = ZSTD_createCCtx();
    if (!zctx_) throw Error("mcap: cannot create a zstd context");
    ZSTD_CCtx_setParameter(static_cast<ZSTD_CCtx*>(zctx_), ZSTD_c_compressionLevel,
                           opt_.zstd_level);
  }
  write_raw(kMagic, sizeof kMagic);
  std::string h;
  put_str(h, opt_.profile);
  put_str(h, opt_.library);
  write_record(Op::kHeader, h);
}

Writer::~Writer() {
  if (fd_ >= 0) {
    try {
      close();
    } catch (...) {
      ::close(fd_);
      fd_ = -1;
    }
  }
  if (zctx_) ZSTD_freeCCtx(static_cast<ZSTD_CCtx*>(zctx_));
}

void Writer::write_raw(const void* p, std::size_t n) {
  if (fd_ < 0) throw Error(path_.string() + ": write after close");
  if (in_data_) data_crc_ = crc_update(data_crc_, p, n);
  const auto* b = static_cast<const char*>(p);
  std::size_t left = n;
  while (left > 0) {
    const ssize_t w = ::write(fd_, b, left);
    if (w < 0) {
      if (errno == EINTR) continue;
      throw Error(path_.string() + ": write failed at byte " + std::to_string(offset_) + ": " +
                  std::strerror(errno));
    }
    b += w;
    left -= static_cast<std::size_t>(w);
    offset_ += static_cast<std::uint64_t>(w);
  }
}

void Writer::write_record(Op op, const std::string& body) {
  std::string r;
  r.reserve(9 + body.size());
  put_u8(r, static_cast<std::uint8_t>(op));
  put_u64(r, body.size());
  r += body;
  write_raw(r.data(), r.size());
}

std::uint16_t Writer::add_schema(const std::string& name, const std::string& encoding,
                                 const std::string& data) {
  Schema s{static_cast<std::uint16_t>(schemas_.size() + 1), name, encoding, data};
  std::string b;
  put_u16(b, s.id);
  put_str(b, s.name);
  put_str(b, s.encoding);
  put_str(b, s.data);  // uint32 length-prefixed bytes: the same wire form as a String
  write_record(Op::kSchema, b);
  schemas_.push_back(std::move(s));
  stats_.schema_count = static_cast<std::uint16_t>(schemas_.size());
  return schemas_.back().id;
}

namespace {
std::string channel_body(const Channel& c) {
  std::string b;
  put_u16(b, c.id);
  put_u16(b, c.schema_id);
  put_str(b, c.topic);
  put_str(b, c.message_encoding);
  put_string_map(b, c.metadata);
  return b;
}
std::string schema_body(const Schema& s) {
  std::string b;
  put_u16(b, s.id);
  put_str(b, s.name);
  put_str(b, s.encoding);
  put_str(b, s.data);
  return b;
}
}  // namespace

std::uint16_t Writer::add_channel(std::uint16_t schema_id, const std::string& topic,
                                  const std::string& message_encoding, const StringMap& metadata) {
  if (schema_id > schemas_.size()) {
    throw Error("mcap: channel '" + topic + "' names schema " + std::to_string(schema_id) +
                ", which was not added");
  }
  // Channel ids from 1: @mcap/core and Foxglove accept 0, but 1… reads better in tools.
  Channel c{static_cast<std::uint16_t>(channels_.size() + 1), schema_id, topic, message_encoding,
            metadata};
  write_record(Op::kChannel, channel_body(c));
  channels_.push_back(std::move(c));
  stats_.channel_count = static_cast<std::uint32_t>(channels_.size());
  return channels_.back().id;
}

void Writer::write_metadata(const std::string& name, const StringMap& metadata) {
  std::string b;
  put_str(b, name);
  put_string_map(b, metadata);
  const std::uint64_t at = offset_;
  write_record(Op::kMetadata, b);
  metadata_index_.push_back({name, {at, offset_ - at}});
  ++stats_.metadata_count;
  if (opt_.sync) ::fdatasync(fd_);  // run metadata is written once and must survive a crash
}

void Writer::write_message(std::uint16_t channel_id, std::uint32_t sequence,
                           std::uint64_t log_time_ns, std::uint64_t publish_time_ns,
                           std::string_view data) {
  if (channel_id == 0 || channel_id > channels_.size()) {
    throw Error("mcap: message on channel " + std::to_string(channel_id) + ", which was not added");
  }
  if (!chunk_.empty() &&
      (log_time_ns >= chunk_start_ + opt_.max_chunk_span_ns || log_time_ns < chunk_start_ ||
       chunk_.size() + data.size() + 31 > opt_.max_chunk_bytes)) {
    close_chunk();
  }
  if (chunk_.empty()) {
    chunk_start_ = log_time_ns;
    chunk_end_ = log_time_ns;
  }
  chunk_start_ = std::min(chunk_start_, log_time_ns);
  chunk_end_ = std::max(chunk_end_, log_time_ns);
  chunk_index_[channel_id].push_back({log_time_ns, chunk_.size()});
  put_u8(chunk_, static_cast<std::uint8_t>(Op::kMessage));
  put_u64(chunk_, 2 + 4 + 8 + 8 + data.size());
  put_u16(chunk_, channel_id);
  put_u32(chunk_, sequence);
  put_u64(chunk_, log_time_ns);
  put_u64(chunk_, publish_time_ns);
  chunk_.append(data);

  if (stats_.message_count == 0) {
    stats_.message_start_time = log_time_ns;
    stats_.message_end_time = log_time_ns;
  }
  stats_.message_start_time = std::min(stats_.message_start_time, log_time_ns);
  stats_.message_end_time = std::max(stats_.message_end_time, log_time_ns);
  ++stats_.message_count;
  ++stats_.channel_message_counts[channel_id];
}

void Writer::close_chunk() {
  if (chunk_.empty()) return;
  std::string records;
  if (zctx_) {
    records.resize(ZSTD_compressBound(chunk_.size()));
    const std::size_t n = ZSTD_compress2(static_cast<ZSTD_CCtx*>(zctx_), records.data(),
                                         records.size(), chunk_.data(), chunk_.size());
    if (ZSTD_isError(n)) throw Error(std::string("mcap: zstd: ") + ZSTD_getErrorName(n));
    records.resize(n);
  } else {
    records = chunk_;
  }
  std::string b;
  put_u64(b, chunk_start_);
  put_u64(b, chunk_end_);
  put_u64(b, chunk_.size());
  put_u32(b, static_cast<std::uint32_t>(
                 crc_update(::crc32(0L, Z_NULL, 0), chunk_.data(), chunk_.size())));
  put_str(b, opt_.compression);
  put_u64(b, records.size());
  b += records;

  ChunkIndex ci;
  ci.message_start_time = chunk_start_;
  ci.message_end_time = chunk_end_;
  ci.chunk_start_offset = offset_;
  ci.compression = opt_.compression;
  ci.compressed_size = records.size();
  ci.uncompressed_size = chunk_.size();
  // One buffer and one write(2) for the chunk and its indexes: a crash mid-write leaves a
  // truncated tail that the streaming reader detects, never a chunk without its data.
  std::string out;
  put_u8(out, static_cast<std::uint8_t>(Op::kChunk));
  put_u64(out, b.size());
  out += b;
  ci.chunk_length = out.size();
  for (const auto& [ch, entries] : chunk_index_) {  // ordered by channel id
    ci.message_index_offsets[ch] = offset_ + out.size();
    std::string mi;
    put_u16(mi, ch);
    put_u32(mi, static_cast<std::uint32_t>(entries.size() * 16));
    for (const auto& [t, off] : entries) {
      put_u64(mi, t);
      put_u64(mi, off);
    }
    put_u8(out, static_cast<std::uint8_t>(Op::kMessageIndex));
    put_u64(out, mi.size());
    out += mi;
  }
  ci.message_index_length = out.size() - ci.chunk_length;
  write_raw(out.data(), out.size());
  if (opt_.sync && ::fdatasync(fd_) != 0) {
    throw Error(path_.string() + ": fdatasync failed: " + std::strerror(errno));
  }
  chunk_indexes_.push_back(std::move(ci));
  ++stats_.chunk_count;
  chunk_.clear();
  chunk_index_.clear();
}

void Writer::close() {
  if (fd_ < 0) return;
  close_chunk();
  {
    std::string b;
    put_u32(b, static_cast<std::uint32_t>(data_crc_));
    in_data_ = false;
    write_record(Op::kDataEnd, b);
  }
  // The summary, grouped by opcode, built in memory so its CRC covers exactly what is written.
  const std::uint64_t summary_start = offset_;
  std::string s;
  struct Group {
    Op op;
    std::uint64_t start, length;
  };
  std::vector<Group> groups;
  auto group = [&](Op op, const std::vector<std::string>& bodies) {
    if (bodies.empty()) return;
    const std::uint64_t start = summary_start + s.size();
    for (const auto& body : bodies) {
      put_u8(s, static_cast<std::uint8_t>(op));
      put_u64(s, body.size());
      s += body;
    }
    groups.push_back({op, start, summary_start + s.size() - start});
  };
  std::vector<std::string> bodies;
  for (const auto& sc : schemas_) bodies.push_back(schema_body(sc));
  group(Op::kSchema, bodies);
  bodies.clear();
  for (const auto& c : channels_) bodies.push_back(channel_body(c));
  group(Op::kChannel, bodies);
  bodies.clear();
  {
    std::string b;
    put_u64(b, stats_.message_count);
    put_u16(b, stats_.schema_count);
    put_u32(b, stats_.channel_count);
    put_u32(b, stats_.attachment_count);
    put_u32(b, stats_.metadata_count);
    put_u32(b, stats_.chunk_count);
    put_u64(b, stats_.message_start_time);
    put_u64(b, stats_.message_end_time);
    put_u16_u64_map(b, stats_.channel_message_counts);
    group(Op::kStatistics, {b});
  }
  for (const auto& ci : chunk_indexes_) {
    std::string b;
    put_u64(b, ci.message_start_time);
    put_u64(b, ci.message_end_time);
    put_u64(b, ci.chunk_start_offset);
    put_u64(b, ci.chunk_length);
    put_u16_u64_map(b, ci.message_index_offsets);
    put_u64(b, ci.message_index_length);
    put_str(b, ci.compression);
    put_u64(b, ci.compressed_size);
    put_u64(b, ci.uncompressed_size);
    bodies.push_back(std::move(b));
  }
  group(Op::kChunkIndex, bodies);
  bodies.clear();
  for (const auto& [name, where] : metadata_index_) {
    std::string b;
    put_u64(b, where.first);
    put_u64(b, where.second);
    put_str(b, name);
    bodies.push_back(std::move(b));
  }
  group(Op::kMetadataIndex, bodies);
  const std::uint64_t summary_offset_start = summary_start + s.size();
  for (const auto& g : groups) {
    std::string b;
    put_u8(b, static_cast<std::uint8_t>(g.op));
    put_u64(b, g.start);
    put_u64(b, g.length);
    put_u8(s, static_cast<std::uint8_t>(Op::kSummaryOffset));
    put_u64(s, b.size());
    s += b;
  }
  // Footer: its CRC covers the summary and the footer up to (not including) the CRC field.
  put_u8(s, static_cast<std::uint8_t>(Op::kFooter));
  put_u64(s, 8 + 8 + 4);
  put_u64(s, summary_start);
  put_u64(s, summary_offset_start);
  put_u32(s, static_cast<std::uint32_t>(crc_update(::crc32(0L, Z_NULL, 0), s.data(), s.size())));
  s.append(reinterpret_cast<const char*>(kMagic), sizeof kMagic);
  write_raw(s.data(), s.size());
  const int fd = fd_;
  fd_ = -1;
  const bool synced = !opt_.sync || ::fsync(fd) == 0;
  const int err = errno;
  if (::close(fd) != 0 || !synced) {
    throw Error(path_.string() + ": closing failed: " + std::strerror(synced ? errno : err));
  }
}

}  // namespace drivesim::recorder::mcap
