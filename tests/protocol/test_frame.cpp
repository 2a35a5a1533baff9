// Framing: header layout, incremental decoding, hostile headers, and a
// bounded mutation loop over the decoder (the in-CTest twin of
// tests/fuzz/fuzz_frame.cpp).
#include <protocol/frame.hpp>
#include <protocol/messages.hpp>

#include <gtest/gtest.h>

#include <random>

using namespace protocol;

namespace {

RenderRequest sample_request() {
  RenderRequest r;
  r.camera.position = {1.5f, 2.0f, 7.0f};
  r.camera.target = {0.0f, 0.5f, 0.0f};
  r.camera.width = 64;
  r.camera.height = 48;
  r.kernel = "halton";
  r.samples = 32;
  r.radius_m = 0.25f;
  r.query_set = {1, 2};
  r.environment_set = {3};
  r.refine = true;
  r.deadline_ms = 1500;
  return r;
}

std::vector<Frame> decode_all(FrameDecoder& dec, std::span<const uint8_t> bytes) {
  dec.feed(bytes);
  std::vector<Frame> out;
  while (auto f = dec.next()) out.push_back(std::move(*f));
  return out;
}

}  // namespace

TEST(Frame, HeaderIsLittleEndianAtFixedOffsets) {
  FrameHeader h;
  h.type = uint16_t(MessageType::RenderRequest);
  h.payload_length = 0x01020304u;
  h.request_id = 0x1122334455667788ull;
  h.blob_length[2] = 0xA0B0C0D0u;
  uint8_t b[kHeaderSize];
  encode_header(h, b);
  EXPECT_EQ(b[0], 'S');
  EXPECT_EQ(b[1], 'S');
  EXPECT_EQ(b[2], 'D');
  EXPECT_EQ(b[3], 'F');
  EXPECT_EQ(b[4], kProtocolVersion & 0xff);
  EXPECT_EQ(b[6], uint8_t(MessageType::RenderRequest));
  EXPECT_EQ(b[12], 0x04);
  EXPECT_EQ(b[15], 0x01);
  EXPECT_EQ(b[16], 0x88);
  EXPECT_EQ(b[23], 0x11);
  EXPECT_EQ(b[32], 0xD0);
  EXPECT_EQ(b[35], 0xA0);
  FrameHeader back = decode_header(b);
  EXPECT_EQ(back.request_id, h.request_id);
  EXPECT_EQ(back.payload_length, h.payload_length);
  EXPECT_EQ(back.blob_length[2], h.blob_length[2]);
}

TEST(Frame, ByteByByteDecodingYieldsTheSameFrames) {
  std::vector<uint8_t> stream;
  for (uint64_t id = 1; id <= 3; ++id) {
    auto f = encode(id, sample_request());
    stream.insert(stream.end(), f.begin(), f.end());
  }
  FrameDecoder dec;
  std::vector<Frame> got;
  for (uint8_t byte : stream) {
    dec.feed(std::span<const uint8_t>(&byte, 1));
    while (auto f = dec.next()) got.push_back(std::move(*f));
    ASSERT_FALSE(dec.error()) << dec.error()->message;
  }
  ASSERT_EQ(got.size(), 3u);
  for (uint64_t i = 0; i < 3; ++i) {
    EXPECT_EQ(got[i].request_id(), i + 1);
    auto d = decode_render_request(got[i]);
    ASSERT_TRUE(d.ok()) << d.error().message;
    EXPECT_EQ(d.value().kernel, "halton");
    EXPECT_EQ(d.value().camera.width, 64);
  }
  EXPECT_EQ(dec.buffered(), 0u);
}

TEST(Frame, TruncatedFrameStaysBuffered) {
  auto f = encode(9, sample_request());
  FrameDecoder dec;
  auto got = decode_all(dec, std::span<const uint8_t>(f.data(), f.size() - 1));
  EXPECT_TRUE(got.empty());
  EXPECT_FALSE(dec.error());
  EXPECT_EQ(dec.buffered(), f.size() - 1);
  EXPECT_EQ(dec.wanted(), 1u);
}

TEST(Frame, BadMagicRejectedAfterFourBytes) {
  const uint8_t http[] = {'G', 'E', 'T', ' '};
  FrameDecoder dec;
  decode_all(dec, http);
  ASSERT_TRUE(dec.error());
  EXPECT_EQ(dec.error()->code, ErrorCode::BadMagic);
}

TEST(Frame, WrongVersionNamesBothVersions) {
  auto f = encode(1, Hello{});
  f[4] = 7;  // version 7
  FrameDecoder dec;
  decode_all(dec, f);
  ASSERT_TRUE(dec.error());
  EXPECT_EQ(dec.error()->code, ErrorCode::VersionMismatch);
  EXPECT_NE(dec.error()->message.find("version 7"), std::string::npos) << dec.error()->message;
  EXPECT_NE(dec.error()->message.find("versions " + std::to_string(kMinProtocolVersion) + " to " +
                                      std::to_string(kProtocolVersion)),
            std::string::npos)
      << dec.error()->message;
  EXPECT_EQ(dec.error_request_id(), 1u);
}

TEST(Frame, OverLimitLengthRejectedBeforeBuffering) {
  FrameHeader h;
  h.type = uint16_t(MessageType::RenderRequest);
  h.payload_length = 0xFFFFFFF0u;  // 4 GiB claimed
  uint8_t b[kHeaderSize];
  encode_header(h, b);
  FrameDecoder dec(FrameLimits{4096, 8192, false});
  decode_all(dec, b);
  ASSERT_TRUE(dec.error());
  EXPECT_EQ(dec.error()->code, ErrorCode::FrameTooLarge);
  // Nothing beyond the header was reserved for the claimed body.
  EXPECT_LE(dec.buffered(), kHeaderSize);
}

TEST(Frame, BlobLengthsCannotOverflowTheLimit) {
  FrameHeader h;
  h.type = uint16_t(MessageType::RenderResult);
  h.payload_length = 16;
  h.blob_length[0] = h.blob_length[1] = h.blob_length[2] = 0xFFFFFFFFu;  // sum wraps in 32 bits
  uint8_t b[kHeaderSize];
  encode_header(h, b);
  FrameDecoder dec(FrameLimits{1 << 20, 1 << 24, true});
  decode_all(dec, b);
  ASSERT_TRUE(dec.error());
  EXPECT_EQ(dec.error()->code, ErrorCode::FrameTooLarge);
}

TEST(Frame, RequestsMayNotCarryBlobs) {
  auto f = encode(1, StatsRequest{});
  FrameHeader h = decode_header(f.data());
  h.blob_length[0] = 4;
  encode_header(h, f.data());
  f.insert(f.end(), {1, 2, 3, 4});
  FrameDecoder dec;  // server side: accept_blobs = false
  decode_all(dec, f);
  ASSERT_TRUE(dec.error());
  EXPECT_EQ(dec.error()->code, ErrorCode::FrameTooLarge);
}

TEST(Frame, UnknownTypeAndFlagsRejected) {
  {
    auto f = encode(1, StatsRequest{});
    f[6] = 0xEE;
    FrameDecoder dec;
    decode_all(dec, f);
    ASSERT_TRUE(dec.error());
    EXPECT_EQ(dec.error()->code, ErrorCode::UnknownMessage);
  }
  {
    auto f = encode(1, StatsRequest{});
    f[8] = 2;  // no such flag (1 is the blob table of version 2)
    FrameDecoder dec;
    decode_all(dec, f);
    ASSERT_TRUE(dec.error());
    EXPECT_EQ(dec.error()->code, ErrorCode::BadFlags);
  }
  {
    auto f = encode(1, StatsRequest{});
    f[36] = 1;
    FrameDecoder dec;
    decode_all(dec, f);
    ASSERT_TRUE(dec.error());
    EXPECT_EQ(dec.error()->code, ErrorCode::BadFlags);
  }
}

TEST(Frame, ErrorsAreSticky) {
  const uint8_t junk[] = {0, 0, 0, 0};
  FrameDecoder dec;
  decode_all(dec, junk);
  ASSERT_TRUE(dec.error());
  auto good = encode(1, StatsRequest{});
  EXPECT_TRUE(decode_all(dec, good).empty());
  EXPECT_EQ(dec.error()->code, ErrorCode::BadMagic);
}

// Thousands of mutated frames: every one must either decode to frames whose
// payloads decode or are rejected with a typed error, or stop with a typed
// framing error — never crash, hang or allocate beyond the limits (ASan/UBSan
// builds run this too).
TEST(FrameMutation, EveryMutantDecodesOrFailsTyped) {
  std::vector<std::vector<uint8_t>> seeds;
  seeds.push_back(encode(1, Hello{1, 1, "secret", "fuzz"}));
  seeds.push_back(encode(2, sample_request()));
  seeds.push_back(encode(3, SceneInfoRequest{}));
  seeds.push_back(encode(4, SetObjectTransform{2, {1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1}}));
  seeds.push_back(encode(5, SetAnimationTime{1.5}));
  seeds.push_back(encode(6, PointQuery{{{0, 0, 0}, {1, 2, 3}}, 2.0f, 1, {2}}));
  seeds.push_back(encode(7, Cancel{2}));
  seeds.push_back(encode(8, StatsRequest{}));
  {
    RenderResult r;
    r.width = 4;
    r.height = 2;
    r.outputs = kOutDistance | kOutNearestId;
    r.distance.assign(8, 0.5f);
    r.nearest_id.assign(8, 3);
    r.stats_json = "{}";
    seeds.push_back(encode(9, r));
  }
  SceneInfo si;
  si.objects.push_back(ObjectEntry{1, "a", "static", 12, {0, 0, 0}, {1, 1, 1}});
  seeds.push_back(encode(10, si));

  std::mt19937 rng(12345);
  int frames_ok = 0, payload_errors = 0, framing_errors = 0, incomplete = 0;
  const int kIterations = 20000;
  for (int it = 0; it < kIterations; ++it) {
    std::vector<uint8_t> m = seeds[rng() % seeds.size()];
    const int edits = 1 + int(rng() % 8);
    for (int e = 0; e < edits; ++e) {
      switch (rng() % 5) {
        case 0: m[rng() % m.size()] ^= uint8_t(1u << (rng() % 8)); break;           // bit flip
        case 1: m[rng() % m.size()] = uint8_t(rng()); break;                         // byte
        case 2: if (m.size() > 1) m.resize(rng() % m.size()); break;                 // truncate
        case 3: m.insert(m.begin() + std::ptrdiff_t(rng() % (m.size() + 1)), uint8_t(rng())); break;
        case 4: {                                                                    // payload-only edits
          if (m.size() > kHeaderSize) m[kHeaderSize + rng() % (m.size() - kHeaderSize)] = uint8_t(rng());
          break;
        }
      }
      if (m.empty()) m.push_back(0);
    }
    FrameDecoder dec(FrameLimits{1 << 16, 1 << 17, true});
    // Feed in random-sized pieces to exercise the incremental path.
    size_t at = 0;
    bool any = false;
    while (at < m.size()) {
      size_t n = std::min<size_t>(m.size() - at, 1 + rng() % 64);
      dec.feed(std::span<const uint8_t>(m.data() + at, n));
      at += n;
      while (auto f = dec.next()) {
        any = true;
        ProtocolError e = decode_any(*f);
        if (e.code == ErrorCode::None) ++frames_ok;
        else {
          ASSERT_FALSE(e.message.empty());
          ++payload_errors;
        }
      }
    }
    if (dec.error()) {
      ASSERT_NE(dec.error()->code, ErrorCode::None);
      ASSERT_FALSE(dec.error()->message.empty());
      ++framing_errors;
    } else if (!any) {
      ++incomplete;  // a truncation: the decoder waits for more bytes
      ASSERT_GT(dec.wanted(), 0u);
    }
  }
  // The mix must exercise every outcome.
  EXPECT_GT(frames_ok, 0);
  EXPECT_GT(payload_errors, 100);
  EXPECT_GT(framing_errors, 100);
  EXPECT_GT(incomplete, 0);
  std::printf("mutation loop: %d iterations, %d valid, %d payload errors, %d framing errors, %d incomplete\n",
              kIterations, frames_ok, payload_errors, framing_errors, incomplete);
}

// The blob table of version 2: entries round-trip; a table whose entries
// disagree with its length, one with too many entries, a table flag in a
// version-1 header, and a table on a frame that may carry no blobs are
// refused before anything is copied; a frame with a table cannot be
// re-stamped as version 1.
TEST(Frame, BlobTableRoundTripAndHostileTables) {
  const std::vector<uint8_t> payload = {1, 2, 3, 4};
  const std::vector<uint8_t> a = {9, 9, 9, 9, 9, 9, 9, 9}, b = {7, 7, 7, 7};
  const TableBlobRef table[] = {{BlobKind::Depth, a}, {BlobKind::VisibleId, b}};
  auto bytes = encode_frame(MessageType::RenderResult, 5, payload, {}, table);
  FrameLimits lim;
  lim.accept_blobs = true;
  {
    FrameDecoder dec(lim);
    dec.feed(bytes);
    auto f = dec.next();
    ASSERT_TRUE(f) << (dec.error() ? dec.error()->message : "");
    EXPECT_EQ(f->header.flags, kFlagBlobTable);
    ASSERT_EQ(f->table.size(), 2u);
    EXPECT_EQ(f->table[0].kind, BlobKind::Depth);
    EXPECT_EQ(f->table[0].bytes, a);
    EXPECT_EQ(f->table[1].kind, BlobKind::VisibleId);
    EXPECT_EQ(f->table[1].bytes, b);
    EXPECT_EQ(f->payload, payload);
  }
  auto refused = [&](std::vector<uint8_t> v, ErrorCode code) {
    FrameDecoder dec(lim);
    dec.feed(v);
    EXPECT_FALSE(dec.next());
    ASSERT_TRUE(dec.error());
    EXPECT_EQ(dec.error()->code, code) << dec.error()->message;
  };
  {  // an entry longer than the table
    auto v = bytes;
    const size_t entry0_len = kHeaderSize + payload.size() + 4 + 4;
    v[entry0_len] = 200;
    refused(v, ErrorCode::FrameTooLarge);
  }
  {  // a count beyond kMaxTableBlobs
    auto v = bytes;
    v[kHeaderSize + payload.size()] = uint8_t(kMaxTableBlobs + 1);
    refused(v, ErrorCode::FrameTooLarge);
  }
  {  // the flag in a version-1 header
    auto v = bytes;
    v[4] = 1;
    refused(v, ErrorCode::BadFlags);
  }
  {  // a table length without the flag
    auto v = encode_frame(MessageType::RenderResult, 5, payload);
    v[36] = 8;
    refused(v, ErrorCode::BadFlags);
  }
  {  // a table on a frame that may carry no blobs
    auto v = encode_frame(MessageType::Stats, 5, payload, {}, table);
    refused(v, ErrorCode::FrameTooLarge);
  }
  EXPECT_THROW(set_frame_version(bytes, 1), std::logic_error);
  auto plain = encode_frame(MessageType::Ack, 1, payload);
  set_frame_version(plain, 1);
  EXPECT_EQ(plain[4], 1);
}
