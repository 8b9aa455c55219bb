// The cab protocol: encode, decode, the streaming decoder's resynchronisation and counters
// (drivers/protocol/src/cab.cpp).
#include "drivesim/protocol/cab.hpp"

#include <gtest/gtest.h>

#include <cstring>
#include <random>
#include <vector>

#include "alloc_counter.hpp"
#include "drivesim/protocol/cobs.hpp"
#include "drivesim/protocol/crc.hpp"

namespace drivesim::protocol {
namespace {

using Bytes = std::vector<std::uint8_t>;

CabInputs sample_inputs(int i) {
  CabInputs m{};
  m.cab_time_us = 1000u * static_cast<std::uint32_t>(i);
  m.steering_counts = -12345 + 17 * i;
  m.accelerator_counts = static_cast<std::uint16_t>(400 + i);
  m.brake_counts = static_cast<std::uint16_t>(3000 - i);
  m.clutch_counts = 4095;
  m.gear = kCabGearDrive;
  m.estop = static_cast<std::uint8_t>(i % 2);
  m.buttons = kCabButtonHorn | kCabButtonIndicatorLeft;
  return m;
}

Bytes frame_bytes(const CabMessage& m, std::uint16_t seq) {
  Bytes out(kCabMaxFrameBytes);
  const std::size_t n = encode_cab_frame(m, seq, out);
  EXPECT_GT(n, 0u);
  out.resize(n);
  return out;
}

// A hand-built frame with any header and body (for the rejection tests).
Bytes raw_frame(std::uint8_t version, std::uint8_t type, std::uint16_t seq, const Bytes& body,
                bool break_crc = false) {
  Bytes p{version, type, static_cast<std::uint8_t>(seq & 0xFF),
          static_cast<std::uint8_t>(seq >> 8)};
  p.insert(p.end(), body.begin(), body.end());
  std::uint16_t crc = crc16_ccitt_false(p);
  if (break_crc) crc ^= 0x0100;
  p.push_back(static_cast<std::uint8_t>(crc & 0xFF));
  p.push_back(static_cast<std::uint8_t>(crc >> 8));
  Bytes out(cobs_max_encoded_size(p.size()) + 2);
  out[0] = 0;
  const std::size_t n = cobs_encode(p, {out.data() + 1, out.size() - 1});
  out[n + 1] = 0;
  out.resize(n + 2);
  return out;
}

template <class T>
Bytes body_of(const T& m) {
  Bytes b(sizeof(T));
  std::memcpy(b.data(), &m, sizeof(T));
  return b;
}

std::vector<CabFrame> feed_all(CabStreamDecoder& d, const Bytes& bytes) {
  std::vector<CabFrame> got;
  d.feed(bytes, [&](const CabFrame& f) { got.push_back(f); });
  return got;
}

TEST(CabProtocol, EveryMessageTypeRoundTrips) {
  TorqueCommand t{};
  ASSERT_TRUE(torque_to_wire(-3.25, t.torque_nm_x1000));
  t.enable = 1;
  t.echo_seq = 4242;
  PedalFeel pf{};
  pf.accelerator = {150, 8000, 20, 30};
  pf.brake = {400, 30000, 100, 50};
  pf.clutch = {800, 12000, 50, 80};
  CabStatus st{};
  st.uptime_ms = 123456;
  st.status = kCabStatusMotorEnabled | kCabStatusIndexFound;
  st.faults = kCabFaultMotorOvertemp;
  st.motor_current_ma = -2500;
  st.board_temp_c_x100 = 4210;
  st.supply_mv = 24100;
  Instruments in{};
  in.speed_mps_x100 = 2778;
  in.engine_speed_radps_x10 = 3142;
  in.lamps = kLampAbs | kLampIndicatorRight;
  in.selector = kCabGearDrive;
  in.gear = 3;
  HostControl hc{kCabCommandClearFaults, 0, 0};
  const std::vector<CabMessage> msgs{sample_inputs(3), st, t, pf, in, hc};

  CabStreamDecoder d;
  Bytes stream;
  for (std::size_t i = 0; i < msgs.size(); ++i) {
    const Bytes f = frame_bytes(msgs[i], static_cast<std::uint16_t>(100 + i));
    stream.insert(stream.end(), f.begin(), f.end());
  }
  const auto got = feed_all(d, stream);
  ASSERT_EQ(got.size(), msgs.size());
  for (std::size_t i = 0; i < msgs.size(); ++i) {
    EXPECT_EQ(got[i].seq, 100 + i);
    ASSERT_EQ(got[i].message.index(), msgs[i].index());
    std::visit(
        [&](const auto& want) {
          using T = std::decay_t<decltype(want)>;
          const T& have = std::get<T>(got[i].message);
          EXPECT_EQ(std::memcmp(&have, &want, sizeof(T)), 0) << "message " << i;
        },
        msgs[i]);
  }
  EXPECT_DOUBLE_EQ(torque_from_wire(std::get<TorqueCommand>(got[2].message).torque_nm_x1000),
                   -3.25);
  EXPECT_EQ(d.counters().frames, msgs.size());
  EXPECT_EQ(d.counters().sequence_gaps, 0u);
}

TEST(CabProtocol, DecodesFromArbitraryChunks) {
  Bytes stream;
  for (int i = 0; i < 300; ++i) {
    const Bytes f = frame_bytes(sample_inputs(i), static_cast<std::uint16_t>(i));
    stream.insert(stream.end(), f.begin(), f.end());
  }
  std::mt19937 rng(11);
  CabStreamDecoder d;
  std::vector<CabFrame> got;
  for (std::size_t at = 0; at < stream.size();) {
    const std::size_t n = std::min<std::size_t>(1 + rng() % 40, stream.size() - at);
    d.feed({stream.data() + at, n}, [&](const CabFrame& f) { got.push_back(f); });
    at += n;
  }
  ASSERT_EQ(got.size(), 300u);
  for (int i = 0; i < 300; ++i) {
    const auto& m = std::get<CabInputs>(got[i].message);
    EXPECT_EQ(m.steering_counts, sample_inputs(i).steering_counts);
    EXPECT_EQ(got[i].seq, i);
  }
  EXPECT_EQ(d.counters().frames, 300u);
  EXPECT_EQ(d.counters().crc_errors + d.counters().framing_errors, 0u);
}

TEST(CabProtocol, ResynchronisesAfterGarbage) {
  std::mt19937 rng(5);
  Bytes stream;
  int sent = 0;
  for (int block = 0; block < 50; ++block) {
    for (int k = 0; k < 3; ++k) {
      const Bytes f = frame_bytes(sample_inputs(sent), static_cast<std::uint16_t>(sent));
      stream.insert(stream.end(), f.begin(), f.end());
      ++sent;
    }
    // Line noise: random bytes, zeros included, sometimes longer than any frame.
    const std::size_t n = 1 + rng() % (block % 5 == 0 ? 200 : 20);
    for (std::size_t i = 0; i < n; ++i) stream.push_back(static_cast<std::uint8_t>(rng()));
  }
  CabStreamDecoder d;
  const auto got = feed_all(d, stream);
  // The leading delimiter of each frame ends the garbage before it: no good frame is lost.
  ASSERT_EQ(got.size(), static_cast<std::size_t>(sent));
  for (int i = 0; i < sent; ++i) EXPECT_EQ(got[i].seq, i);
  const CabLinkCounters& c = d.counters();
  EXPECT_EQ(c.frames, static_cast<std::uint64_t>(sent));
  EXPECT_EQ(c.sequence_gaps, 0u);
  EXPECT_GT(c.framing_errors + c.crc_errors, 0u);
  EXPECT_EQ(c.bytes, stream.size());
}

TEST(CabProtocol, CorruptedFrameIsCountedAndTheNextOneDecodes) {
  CabStreamDecoder d;
  Bytes a = frame_bytes(sample_inputs(0), 0);
  Bytes b = frame_bytes(sample_inputs(1), 1);
  const Bytes c = frame_bytes(sample_inputs(2), 2);
  b[6] ^= 0x04;  // one bit flipped inside the COBS bytes of frame 1 (never a delimiter)
  ASSERT_NE(b[6], 0);
  Bytes stream = a;
  stream.insert(stream.end(), b.begin(), b.end());
  stream.insert(stream.end(), c.begin(), c.end());
  const auto got = feed_all(d, stream);
  ASSERT_EQ(got.size(), 2u);
  EXPECT_EQ(got[0].seq, 0);
  EXPECT_EQ(got[1].seq, 2);
  EXPECT_EQ(d.counters().crc_errors + d.counters().framing_errors, 1u);
  EXPECT_EQ(d.counters().sequence_gaps, 1u);
  EXPECT_EQ(d.counters().frames_lost, 1u);
}

TEST(CabProtocol, CountsEachKindOfRejection) {
  CabStreamDecoder d;
  const Bytes good_body = body_of(sample_inputs(0));
  const auto in = static_cast<std::uint8_t>(CabMessageType::kInputs);

  feed_all(d, raw_frame(kCabProtocolVersion + 1, in, 0, good_body));
  EXPECT_EQ(d.counters().version_mismatches, 1u);
  EXPECT_EQ(d.last_error(), CabDecodeError::kVersion);

  feed_all(d, raw_frame(kCabProtocolVersion, in, 0, good_body, /*break_crc=*/true));
  EXPECT_EQ(d.counters().crc_errors, 1u);

  feed_all(d, raw_frame(kCabProtocolVersion, 0x7E, 0, good_body));
  EXPECT_EQ(d.counters().unknown_types, 1u);

  Bytes short_body(good_body.begin(), good_body.end() - 1);
  feed_all(d, raw_frame(kCabProtocolVersion, in, 0, short_body));
  EXPECT_EQ(d.counters().length_errors, 1u);

  CabInputs bad = sample_inputs(0);
  bad.gear = 7;
  feed_all(d, raw_frame(kCabProtocolVersion, in, 0, body_of(bad)));
  bad = sample_inputs(0);
  bad.estop = 2;
  feed_all(d, raw_frame(kCabProtocolVersion, in, 0, body_of(bad)));
  TorqueCommand t{};
  t.torque_nm_x1000 = INT16_MIN;
  feed_all(d, raw_frame(kCabProtocolVersion, static_cast<std::uint8_t>(CabMessageType::kTorque), 0,
                        body_of(t)));
  EXPECT_EQ(d.counters().range_errors, 3u);
  EXPECT_EQ(d.last_error(), CabDecodeError::kRange);

  // Too short for a header and CRC, bad COBS, and a run longer than any frame.
  feed_all(d, Bytes{0x00, 0x02, 0x11, 0x00});
  feed_all(d, Bytes{0x00, 0x09, 0x11, 0x22, 0x00});
  Bytes run(100, 0x55);
  run.push_back(0x00);
  feed_all(d, run);
  EXPECT_EQ(d.counters().framing_errors, 3u);

  EXPECT_EQ(d.counters().frames, 0u);
  // And the decoder still works.
  const auto got = feed_all(d, frame_bytes(sample_inputs(9), 9));
  ASSERT_EQ(got.size(), 1u);
  EXPECT_STRNE(to_string(CabDecodeError::kCrc), "?");
}

TEST(CabProtocol, SequenceGapsWrapAndDuplicates) {
  CabStreamDecoder d;
  Bytes s;
  for (int s_int : {65534, 65535, 0, 1, 5, 5, 6}) {
    const auto seq = static_cast<std::uint16_t>(s_int);
    const Bytes f = frame_bytes(sample_inputs(seq % 7), seq);
    s.insert(s.end(), f.begin(), f.end());
  }
  const auto got = feed_all(d, s);
  EXPECT_EQ(got.size(), 6u);  // the repeated 5 is dropped
  EXPECT_EQ(d.counters().sequence_gaps, 1u);
  EXPECT_EQ(d.counters().frames_lost, 3u);  // 2, 3, 4
  EXPECT_EQ(d.counters().duplicates, 1u);
}

TEST(CabProtocol, ResetStreamDropsThePartialFrameAndTheSequence) {
  CabStreamDecoder d;
  const Bytes a = frame_bytes(sample_inputs(0), 10);
  feed_all(d, a);
  const Bytes b = frame_bytes(sample_inputs(1), 11);
  feed_all(d, Bytes(b.begin(), b.begin() + 8));  // cable pulled mid-frame
  d.reset_stream();
  // The cab restarted: its sequence starts again from 0, which is not a gap after a reset.
  Bytes c = frame_bytes(sample_inputs(2), 0);
  c.erase(c.begin());  // and even without the leading delimiter the frame decodes
  const auto got = feed_all(d, c);
  ASSERT_EQ(got.size(), 1u);
  EXPECT_EQ(d.counters().sequence_gaps, 0u);
  EXPECT_EQ(d.counters().framing_errors + d.counters().crc_errors, 0u);
}

TEST(CabProtocol, EncoderRefusesOutOfRangeFieldsAndSmallBuffers) {
  Bytes out(kCabMaxFrameBytes);
  CabInputs bad = sample_inputs(0);
  bad.gear = kCabGearMax + 1;
  EXPECT_EQ(encode_cab_frame(bad, 0, out), 0u);
  TorqueCommand t{};
  t.enable = 3;
  EXPECT_EQ(encode_cab_frame(t, 0, out), 0u);
  Instruments in{};
  in.gear = 12;
  EXPECT_EQ(encode_cab_frame(in, 0, out), 0u);
  HostControl hc{};
  hc.command = 99;
  EXPECT_EQ(encode_cab_frame(hc, 0, out), 0u);
  std::uint8_t small[10];
  EXPECT_EQ(encode_cab_frame(sample_inputs(0), 0, small), 0u);
  // The largest message fits kCabMaxFrameBytes.
  EXPECT_GT(encode_cab_frame(PedalFeel{}, 0, out), 0u);
  EXPECT_LE(encode_cab_frame(PedalFeel{}, 0, out), kCabMaxFrameBytes);
}

TEST(CabProtocol, TorqueConversionIsRangeChecked) {
  std::int16_t raw = 0;
  EXPECT_TRUE(torque_to_wire(32.767, raw));
  EXPECT_EQ(raw, 32767);
  EXPECT_TRUE(torque_to_wire(-32.767, raw));
  EXPECT_EQ(raw, -32767);
  raw = 5;
  EXPECT_FALSE(torque_to_wire(32.768, raw));
  EXPECT_FALSE(torque_to_wire(-40.0, raw));
  EXPECT_FALSE(torque_to_wire(std::numeric_limits<double>::quiet_NaN(), raw));
  EXPECT_FALSE(torque_to_wire(std::numeric_limits<double>::infinity(), raw));
  EXPECT_EQ(raw, 5);  // untouched on refusal
  EXPECT_TRUE(torque_to_wire(0.0004, raw));
  EXPECT_EQ(raw, 0);
}

// Random line content (mutated good frames, noise, zeros): never a crash, and every run of bytes
// between two delimiters is either delivered or counted once.
TEST(CabProtocol, EveryRunIsDeliveredOrCountedOnce) {
  std::mt19937 rng(1234);
  Bytes stream;
  for (int i = 0; i < 3000; ++i) {
    Bytes f = frame_bytes(sample_inputs(i), static_cast<std::uint16_t>(i));
    switch (rng() % 4) {
      case 0:
        break;  // intact
      case 1:
        f[1 + rng() % (f.size() - 2)] ^= static_cast<std::uint8_t>(1u << (rng() % 8));
        break;
      case 2:
        f.resize(1 + rng() % (f.size() - 1));
        break;  // truncated
      case 3:   // noise
        for (int k = 0, n = static_cast<int>(rng() % 90); k < n; ++k)
          f.push_back(rng() % 8 == 0 ? 0 : static_cast<std::uint8_t>(rng()));
        break;
    }
    stream.insert(stream.end(), f.begin(), f.end());
  }
  stream.push_back(0);
  std::uint64_t runs = 0;
  std::size_t len = 0;
  for (const std::uint8_t b : stream) {
    if (b != 0) {
      ++len;
    } else {
      runs += len > 0;
      len = 0;
    }
  }
  CabStreamDecoder d;
  std::uint64_t delivered = 0;
  for (std::size_t at = 0; at < stream.size(); at += 61)
    d.feed({stream.data() + at, std::min<std::size_t>(61, stream.size() - at)},
           [&](const CabFrame&) { ++delivered; });
  const CabLinkCounters& c = d.counters();
  EXPECT_EQ(delivered, c.frames);
  EXPECT_GT(c.frames, 700u);  // about a quarter intact, plus the noise-tailed ones
  EXPECT_EQ(c.frames + c.duplicates + c.framing_errors + c.crc_errors + c.version_mismatches +
                c.unknown_types + c.length_errors + c.range_errors,
            runs);
  EXPECT_GT(c.sequence_gaps, 0u);
}

TEST(CabProtocol, InstrumentAndPedalFeelConversionsAreRangeChecked) {
  Instruments in{};
  ASSERT_TRUE(instruments_from_si(-12.345, 314.16, kCabGearReverse, -1, kLampAbs, in));
  EXPECT_EQ(in.speed_mps_x100, 1235);  // magnitude, rounded
  EXPECT_EQ(in.engine_speed_radps_x10, 3142);
  EXPECT_EQ(in.gear, -1);
  EXPECT_EQ(in.lamps, kLampAbs);
  const Instruments before = in;
  EXPECT_FALSE(instruments_from_si(700.0, 100, kCabGearDrive, 1, 0, in));  // > 655.35 m/s
  EXPECT_FALSE(instruments_from_si(10.0, -1.0, kCabGearDrive, 1, 0, in));  // negative rad/s
  EXPECT_FALSE(instruments_from_si(NAN, 100, kCabGearDrive, 1, 0, in));
  EXPECT_FALSE(instruments_from_si(10.0, 100, 4, 1, 0, in));  // no selector 4
  EXPECT_FALSE(instruments_from_si(10.0, 100, kCabGearDrive, 10, 0, in));
  EXPECT_EQ(std::memcmp(&in, &before, sizeof in), 0);
  PedalFeelParams p{};
  ASSERT_TRUE(pedal_feel_from_si(15.0, 8000.0, 2.5, 3.0, p));
  EXPECT_EQ(p.preload_n_x10, 150);
  EXPECT_EQ(p.stiffness_n_per_m, 8000);
  EXPECT_EQ(p.damping_ns_per_m_x10, 25);
  EXPECT_EQ(p.friction_n_x10, 30);
  EXPECT_FALSE(pedal_feel_from_si(-1.0, 8000.0, 2.5, 3.0, p));
  EXPECT_FALSE(pedal_feel_from_si(15.0, 70000.0, 2.5, 3.0, p));
  EXPECT_EQ(p.preload_n_x10, 150);
}

TEST(CabProtocol, EncodeAndStreamDecodeDoNotAllocate) {
  Bytes out(kCabMaxFrameBytes);
  CabStreamDecoder d;
  std::size_t frames = 0;
  CabSequence seq;
  test::alloc_counting(true);
  for (int i = 0; i < 1000; ++i) {
    const std::size_t n = encode_cab_frame(sample_inputs(i), seq.next(), out);
    d.feed({out.data(), n}, [&](const CabFrame&) { ++frames; });
  }
  test::alloc_counting(false);
  EXPECT_EQ(test::alloc_count(), 0u);
  EXPECT_EQ(frames, 1000u);
}

}  // namespace
}  // namespace drivesim::protocol
