#include <fcntl.h>
#include <sys/mman.h>
#include <sys/stat.h>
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

constexpr std::uint64_t kRecordPrefix = 9;  // opcode + uint64 length
constexpr std::uint64_t kFooterRecord = kRecordPrefix + 20;

unsigned long crc_of(const unsigned char* p, std::uint64_t n) {
  unsigned long crc = ::crc32(0L, Z_NULL, 0);
  while (n > 0) {
    const auto step = static_cast<uInt>(std::min<std::uint64_t>(n, 1u << 30));
    crc = ::crc32(crc, p, step);
    p += step;
    n -= step;
  }
  return crc;
}

const char* op_name(std::uint8_t op) {
  switch (static_cast<Op>(op)) {
    case Op::kHeader:
      return "header";
    case Op::kFooter:
      return "footer";
    case Op::kSchema:
      return "schema";
    case Op::kChannel:
      return "channel";
    case Op::kMessage:
      return "message";
    case Op::kChunk:
      return "chunk";
    case Op::kMessageIndex:
      return "message index";
    case Op::kChunkIndex:
      return "chunk index";
    case Op::kAttachment:
      return "attachment";
    case Op::kAttachmentIndex:
      return "attachment index";
    case Op::kStatistics:
      return "statistics";
    case Op::kMetadata:
      return "metadata";
    case Op::kMetadataIndex:
      return "metadata index";
    case Op::kSummaryOffset:
      return "summary offset";
    case Op::kDataEnd:
      return "data end";
  }
  return "unknown";
}

Schema parse_schema(Cursor c) {
  Schema s;
  s.id = c.u16("schema id");
  s.name = c.str("schema name");
  s.encoding = c.str("schema encoding");
  s.data = c.str("schema data");
  return s;
}
Channel parse_channel(Cursor c) {
  Channel ch;
  ch.id = c.u16("channel id");
  ch.schema_id = c.u16("channel schema id");
  ch.topic = c.str("channel topic");
  ch.message_encoding = c.str("channel message encoding");
  ch.metadata = c.string_map("channel metadata");
  return ch;
}
Metadata parse_metadata(Cursor c) {
  Metadata m;
  m.name = c.str("metadata name");
  m.metadata = c.string_map("metadata map");
  return m;
}

}  // namespace

Reader::Reader(const std::filesystem::path& file) : path_(file) {
  fd_ = ::open(file.c_str(), O_RDONLY | O_CLOEXEC);
  if (fd_ < 0) throw Error(file.string() + ": cannot open: " + std::strerror(errno));
  struct stat st {};
  if (::fstat(fd_, &st) != 0) throw Error(file.string() + ": cannot stat: " + std::strerror(errno));
  size_ = static_cast<std::uint64_t>(st.st_size);
  if (size_ < sizeof kMagic || size_ == 0) {
    ::close(fd_);
    fd_ = -1;
    throw Error(file.string() + ": " + std::to_string(size_) +
                " bytes: too short for an MCAP file (no magic)");
  }
  void* p = ::mmap(nullptr, size_, PROT_READ, MAP_PRIVATE, fd_, 0);
  if (p == MAP_FAILED) {
    ::close(fd_);
    fd_ = -1;
    throw Error(file.string() + ": cannot map: " + std::strerror(errno));
  }
  base_ = static_cast<const unsigned char*>(p);
  if (std::memcmp(base_, kMagic, sizeof kMagic) != 0) {
    throw Error(file.string() + ": not an MCAP file (bad magic at byte 0)");
  }
  // Header: the first record.
  try {
    Cursor c(base_ + 8, size_ - 8);
    const std::uint8_t op = c.u8("header opcode");
    if (op != static_cast<std::uint8_t>(Op::kHeader)) {
      throw Error("the first record is a " + std::string(op_name(op)) + ", not the header");
    }
    const std::uint64_t len = c.u64("header length");
    if (len > c.remaining()) throw Error("header length runs past the end of the file");
    Cursor h(base_ + 8 + kRecordPrefix, len);
    profile_ = h.str("header profile");
    library_ = h.str("header library");
    data_start_ = 8 + kRecordPrefix + len;
  } catch (const Error& e) {
    throw Error(error_at(8, e.what()));
  }
  read_summary();
}

Reader::~Reader() {
  if (base_) ::munmap(const_cast<unsigned char*>(base_), size_);
  if (fd_ >= 0) ::close(fd_);
}

std::string Reader::error_at(std::uint64_t off, const std::string& what) const {
  return path_.string() + ":" + std::to_string(off) + ": " + what;
}

void Reader::read_summary() {
  auto incomplete = [&](const std::string& why) {
    complete_ = false;
    incomplete_reason_ = why;
    schemas_.clear();
    channels_.clear();
    chunk_indexes_.clear();
    metadata_offsets_.clear();
    has_stats_ = false;
  };
  if (size_ < data_start_ + kFooterRecord + 8 || std::memcmp(base_ + size_ - 8, kMagic, 8) != 0) {
    return incomplete("no trailing magic: the file was not closed (recorder killed?)");
  }
  const std::uint64_t footer_at = size_ - 8 - kFooterRecord;
  Cursor f(base_ + footer_at, kFooterRecord);
  if (f.u8("footer opcode") != static_cast<std::uint8_t>(Op::kFooter) ||
      f.u64("footer length") != 20) {
    return incomplete("no footer record before the trailing magic");
  }
  summary_start_ = f.u64("summary start");
  const std::uint64_t summary_offset_start = f.u64("summary offset start");
  const std::uint32_t summary_crc = f.u32("summary crc");
  if (summary_start_ == 0) return incomplete("the file has no summary section");
  if (summary_start_ < data_start_ || summary_start_ > footer_at ||
      (summary_offset_start != 0 &&
       (summary_offset_start < summary_start_ || summary_offset_start > footer_at))) {
    return incomplete("the footer's summary offsets point outside the file");
  }
  if (summary_crc != 0 && crc_of(base_ + summary_start_,
                                 footer_at + kRecordPrefix + 16 - summary_start_) != summary_crc) {
    return incomplete("the summary's CRC does not match (corrupt summary)");
  }
  try {
    Cursor c(base_ + summary_start_,
             (summary_offset_start ? summary_offset_start : footer_at) - summary_start_);
    while (!c.empty()) {
      const std::uint8_t op = c.u8("summary record opcode");
      const std::uint64_t len = c.u64("summary record length");
      Cursor r(reinterpret_cast<const unsigned char*>(c.bytes(len, "summary record").data()), len);
      switch (static_cast<Op>(op)) {
        case Op::kSchema: {
          Schema s = parse_schema(r);
          schemas_[s.id] = std::move(s);
          break;
        }
        case Op::kChannel: {
          Channel ch = parse_channel(r);
          channels_[ch.id] = std::move(ch);
          break;
        }
        case Op::kStatistics:
          stats_.message_count = r.u64("statistics message count");
          stats_.schema_count = r.u16("statistics schema count");
          stats_.channel_count = r.u32("statistics channel count");
          stats_.attachment_count = r.u32("statistics attachment count");
          stats_.metadata_count = r.u32("statistics metadata count");
          stats_.chunk_count = r.u32("statistics chunk count");
          stats_.message_start_time = r.u64("statistics start time");
          stats_.message_end_time = r.u64("statistics end time");
          stats_.channel_message_counts = r.u16_u64_map("statistics channel counts");
          has_stats_ = true;
          break;
        case Op::kChunkIndex: {
          ChunkIndex ci;
          ci.message_start_time = r.u64("chunk index start time");
          ci.message_end_time = r.u64("chunk index end time");
          ci.chunk_start_offset = r.u64("chunk index offset");
          ci.chunk_length = r.u64("chunk index length");
          ci.message_index_offsets = r.u16_u64_map("chunk index message index offsets");
          ci.message_index_length = r.u64("chunk index message index length");
          ci.compression = r.str("chunk index compression");
          ci.compressed_size = r.u64("chunk index compressed size");
          ci.uncompressed_size = r.u64("chunk index uncompressed size");
          if (ci.chunk_start_offset < data_start_ ||
              ci.chunk_start_offset + ci.chunk_length > summary_start_) {
            throw Error("a chunk index points outside the data section");
          }
          chunk_indexes_.push_back(std::move(ci));
          break;
        }
        case Op::kMetadataIndex: {
          const std::uint64_t off = r.u64("metadata index offset");
          if (off < data_start_ || off >= summary_start_) {
            throw Error("a metadata index points outside the data section");
          }
          metadata_offsets_.push_back(off);
          break;
        }
        default:
          break;  // attachment indexes and future records: not ours to read
      }
    }
  } catch (const Error& e) {
    return incomplete(std::string("the summary does not parse: ") + e.what());
  }
  std::sort(chunk_indexes_.begin(), chunk_indexes_.end(),
            [](const ChunkIndex& a, const ChunkIndex& b) {
              return a.chunk_start_offset < b.chunk_start_offset;
            });
  complete_ = true;
}

std::string Reader::read(const std::function<void(const MessageView&)>& on_message,
                         Progress& progress) {
  progress = Progress{};
  metadata_.clear();
  data_crc_ok_ = false;

  // One chunk: CRC of its uncompressed records, then every record inside it.
  auto chunk = [&](Cursor c) {
    c.u64("chunk start time");
    c.u64("chunk end time");
    const std::uint64_t usize = c.u64("chunk uncompressed size");
    const std::uint32_t crc = c.u32("chunk crc");
    const std::string comp = c.str("chunk compression");
    const std::uint64_t csize = c.u64("chunk records length");
    const std::string_view rec = c.bytes(csize, "chunk records");
    std::string plain;
    std::string_view records;
    if (comp.empty()) {
      records = rec;
    } else if (comp == "zstd") {
      // A damaged size must not become a huge allocation: check it against the zstd frame's
      // own content size (when the frame has one) and a bound no sane chunk reaches.
      const unsigned long long frame = ZSTD_getFrameContentSize(rec.data(), rec.size());
      if (frame == ZSTD_CONTENTSIZE_ERROR) throw Error("chunk records are not a zstd frame");
      if (frame != ZSTD_CONTENTSIZE_UNKNOWN && frame != usize) {
        throw Error("chunk header says " + std::to_string(usize) +
                    " bytes uncompressed, its zstd frame says " + std::to_string(frame));
      }
      if (usize > (std::uint64_t{1} << 32)) {
        throw Error("chunk claims " + std::to_string(usize) + " bytes uncompressed (over 4 GiB)");
      }
      plain.resize(usize);
      const std::size_t n = ZSTD_decompress(plain.data(), plain.size(), rec.data(), rec.size());
      if (ZSTD_isError(n)) throw Error(std::string("chunk: zstd: ") + ZSTD_getErrorName(n));
      if (n != usize)
        throw Error("chunk decompressed to " + std::to_string(n) + " bytes, its header says " +
                    std::to_string(usize));
      records = plain;
    } else {
      throw Error("chunk compression '" + comp + "' is not supported (zstd or none)");
    }
    if (records.size() != usize) throw Error("chunk records size does not match its header");
    const auto* rp = reinterpret_cast<const unsigned char*>(records.data());
    if (crc != 0 && crc_of(rp, records.size()) != crc) {
      throw Error("chunk CRC does not match (corrupt chunk)");
    }
    // Deliver only after the whole chunk checked out: the caller never sees half a chunk.
    std::vector<MessageView> msgs;
    Cursor in(rp, records.size());
    while (!in.empty()) {
      const std::uint8_t op = in.u8("chunk record opcode");
      const std::uint64_t len = in.u64("chunk record length");
      Cursor r(reinterpret_cast<const unsigned char*>(in.bytes(len, "chunk record").data()), len);
      if (op == static_cast<std::uint8_t>(Op::kMessage)) {
        MessageView m{};
        m.channel_id = r.u16("message channel");
        m.sequence = r.u32("message sequence");
        m.log_time = r.u64("message log time");
        m.publish_time = r.u64("message publish time");
        m.data = r.bytes(r.remaining(), "message data");
        if (!channels_.count(m.channel_id)) {
          throw Error("message on channel " + std::to_string(m.channel_id) +
                      ", which no channel record defined");
        }
        msgs.push_back(m);
      } else if (op == static_cast<std::uint8_t>(Op::kSchema)) {
        Schema s = parse_schema(r);
        schemas_[s.id] = std::move(s);
      } else if (op == static_cast<std::uint8_t>(Op::kChannel)) {
        Channel ch = parse_channel(r);
        channels_[ch.id] = std::move(ch);
      }
    }
    for (const auto& m : msgs) {
      on_message(m);
      ++progress.messages;
      progress.last_log_time = m.log_time;
    }
    ++progress.chunks;
  };

  if (complete_) {
    // Through the summary: metadata by its index, chunks by theirs.
    for (const std::uint64_t off : metadata_offsets_) {
      try {
        Cursor c(base_ + off, summary_start_ - off);
        if (c.u8("metadata opcode") != static_cast<std::uint8_t>(Op::kMetadata)) {
          throw Error("the metadata index does not point at a metadata record");
        }
        const std::uint64_t len = c.u64("metadata length");
        metadata_.push_back(parse_metadata(
            Cursor(reinterpret_cast<const unsigned char*>(c.bytes(len, "metadata").data()), len)));
      } catch (const Error& e) {
        return error_at(off, e.what());
      }
    }
    for (const ChunkIndex& ci : chunk_indexes_) {
      try {
        Cursor c(base_ + ci.chunk_start_offset, ci.chunk_length);
        if (c.u8("chunk opcode") != static_cast<std::uint8_t>(Op::kChunk)) {
          throw Error("the chunk index does not point at a chunk");
        }
        const std::uint64_t len = c.u64("chunk length");
        if (len + kRecordPrefix != ci.chunk_length) {
          throw Error("chunk length differs from its index");
        }
        chunk(Cursor(reinterpret_cast<const unsigned char*>(c.bytes(len, "chunk").data()), len));
        progress.bytes_ok = ci.chunk_start_offset + ci.chunk_length + ci.message_index_length;
      } catch (const Error& e) {
        return error_at(ci.chunk_start_offset, e.what());
      }
    }
    // The data section's CRC (from the file's first byte to the data end record).
    const std::uint64_t de = summary_start_ - (kRecordPrefix + 4);
    if (summary_start_ >= data_start_ + kRecordPrefix + 4 &&
        base_[de] == static_cast<std::uint8_t>(Op::kDataEnd)) {
      Cursor c(base_ + de + kRecordPrefix, 4);
      const std::uint32_t want = c.u32("data end crc");
      data_crc_ok_ = want == 0 || crc_of(base_, de) == want;
      if (!data_crc_ok_) return error_at(0, "the data section's CRC does not match (corrupt data)");
    }
    progress.bytes_ok = size_;
    return "";
  }

  // Streaming: record by record from the header on, until the data end or the first damage.
  std::uint64_t off = data_start_;
  progress.bytes_ok = off;
  while (off < size_) {
    try {
      if (size_ - off < kRecordPrefix) throw Error("truncated record header");
      Cursor c(base_ + off, size_ - off);
      const std::uint8_t op = c.u8("opcode");
      const std::uint64_t len = c.u64("record length");
      if (len > c.remaining()) {
        throw Error(std::string("truncated ") + op_name(op) + " record: " + std::to_string(len) +
                    " bytes announced, " + std::to_string(c.remaining()) + " in the file");
      }
      Cursor r(base_ + off + kRecordPrefix, len);
      switch (static_cast<Op>(op)) {
        case Op::kSchema: {
          Schema s = parse_schema(r);
          schemas_[s.id] = std::move(s);
          break;
        }
        case Op::kChannel: {
          Channel ch = parse_channel(r);
          channels_[ch.id] = std::move(ch);
          break;
        }
        case Op::kMetadata:
          metadata_.push_back(parse_metadata(r));
          break;
        case Op::kChunk:
          chunk(r);
          break;
        case Op::kMessage:
          throw Error("a message outside a chunk (this reader needs chunks)");
        case Op::kDataEnd:
          progress.bytes_ok = off + kRecordPrefix + len;
          return "";
        case Op::kHeader:
        case Op::kFooter:
          throw Error(std::string("unexpected ") + op_name(op) + " record");
        default:
          break;  // message indexes, attachments, extensions: skipped
      }
      off += kRecordPrefix + len;
      progress.bytes_ok = off;
    } catch (const Error& e) {
      return error_at(off, e.what());
    }
  }
  return error_at(off, "the file ends without a data end record (truncated)");
}

}  // namespace drivesim::recorder::mcap
