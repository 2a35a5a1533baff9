// protocol/frame.hpp — framing of the SSDF wire protocol (docs/architecture.md §7).
//
// A frame on a stream socket (TCP or Unix) is
//   [ 40-byte header ][ payload: one FlatBuffers table ][ blob 0 ][ blob 1 ][ blob 2 ]
// All header integers are little-endian on the wire, written and read byte by
// byte (encode_header / decode_header), so the host's endianness and the
// compiler's struct layout never leak onto the wire. The packed FrameHeader
// struct documents the layout; its size is pinned by static_assert (after
// Tracy's TracyProtocol.hpp).
//
// Layout (offset: field):
//    0: magic          u32  'S' 'S' 'D' 'F' (0x46445353 read as LE u32)
//    4: version        u16  protocol::kProtocolVersion
//    6: type           u16  MessageType
//    8: flags          u32  0, or (version >= 2) kFlagBlobTable
//   12: payload_length u32  FlatBuffers bytes
//   16: request_id     u64  chosen by the client, echoed in the answer
//   24: blob_length[3] u32  distance (f32 LE, H x W), nearest id (u32 LE, H x W), colour (PNG)
//   36: table_length   u32  0, or with kFlagBlobTable the bytes of the blob table after blob 2
//
// The blob table (version 2): u32 count, count entries of {u16 kind, u16 0,
// u32 length}, then the blobs in entry order. Kinds are BlobKind below; the
// lengths must add up to table_length. Version-1 peers never see one.
//
// The header layout is frozen for all versions: a peer can always read the
// version field and answer a mismatch with a clear error.
//
// FrameDecoder is incremental (bytes in, frames out) and never trusts the
// peer: it checks magic, version, flags and every length against its limits
// *before* it buffers the body, so a hostile length costs no allocation.
// Errors are sticky: after one, the stream cannot be resynchronised.
#pragma once

#include <protocol/errors.hpp>
#include <protocol/version.hpp>

#include <array>
#include <cstddef>
#include <cstdint>
#include <optional>
#include <span>
#include <string>
#include <vector>

namespace protocol {

inline constexpr uint32_t kMagic = 0x46445353u;  // "SSDF" as bytes on the wire
inline constexpr size_t kHeaderSize = 40;
inline constexpr int kMaxBlobs = 3;
enum Blob : int { kBlobDistance = 0, kBlobNearestId = 1, kBlobColorPng = 2 };
inline constexpr uint32_t kFlagBlobTable = 1u;
// Blob-table entries (version 2): per-pixel images, row 0 = top, LE.
enum class BlobKind : uint16_t {
  VisibleId = 1,   // u32 H x W: the visible object A(x), 0 = no surface
  Depth = 2,       // f32 H x W: linear view depth of the visible surface, metres; +inf none
  Witness = 3,     // f32 H x W x 3: world point on the nearest other object, NaN where d is not finite
  ErrorBound = 4,  // f32 H x W: how far above the truth d(x) may be, metres; NaN where d is not finite
};
inline constexpr uint32_t kMaxTableBlobs = 16;

enum class MessageType : uint16_t {
  Hello = 1,
  Welcome = 2,
  Error = 3,
  SceneInfoRequest = 10,
  SceneInfo = 11,
  RenderRequest = 12,
  RenderResult = 13,
  SetObjectTransform = 14,
  SetAnimationTime = 15,
  Ack = 16,
  PointQuery = 17,
  PointQueryResult = 18,
  Cancel = 19,
  CancelResult = 20,
  StatsRequest = 21,
  Stats = 22,
  ClearanceRequest = 23,
  ClearanceProgress = 24,
  ClearanceResult = 25,
};
const char* to_string(MessageType type);
bool is_known(uint16_t type);
// Requests are what a client sends (Hello included); the rest are answers.
bool is_request(MessageType type);
// Only RenderResult frames may carry blobs.
bool may_carry_blobs(MessageType type);

#if defined(__GNUC__)
#define PROTOCOL_PACKED __attribute__((packed))
#else
#define PROTOCOL_PACKED
#endif
struct PROTOCOL_PACKED FrameHeader {
  uint32_t magic = kMagic;
  uint16_t version = kProtocolVersion;
  uint16_t type = 0;               // MessageType
  uint32_t flags = 0;
  uint32_t payload_length = 0;     // bytes
  uint64_t request_id = 0;
  uint32_t blob_length[kMaxBlobs] = {0, 0, 0};  // bytes
  uint32_t table_length = 0;       // blob table bytes (kFlagBlobTable), else 0

  uint64_t body_length() const {   // payload + blobs + table, computed in 64 bits (no overflow)
    return uint64_t(payload_length) + blob_length[0] + blob_length[1] + blob_length[2] + table_length;
  }
};
#undef PROTOCOL_PACKED
static_assert(sizeof(FrameHeader) == kHeaderSize, "wire header is 40 bytes");

// Explicit little-endian (de)serialisation of the header.
void encode_header(const FrameHeader& header, uint8_t out[kHeaderSize]);
FrameHeader decode_header(const uint8_t in[kHeaderSize]);

struct TableBlob {
  BlobKind kind{};
  std::vector<uint8_t> bytes;
};

struct Frame {
  FrameHeader header;
  std::vector<uint8_t> payload;
  std::array<std::vector<uint8_t>, kMaxBlobs> blobs;
  std::vector<TableBlob> table;    // the blob table's entries (version 2)
  MessageType type() const { return MessageType(header.type); }
  uint64_t request_id() const { return header.request_id; }
};

// Serialises a whole frame: header (lengths filled in from the spans) +
// payload + blobs.
// table: blob-table entries (version 2; kFlagBlobTable is set when any).
struct TableBlobRef {
  BlobKind kind;
  std::span<const uint8_t> bytes;
};
std::vector<uint8_t> encode_frame(MessageType type, uint64_t request_id, std::span<const uint8_t> payload,
                                  std::span<const std::span<const uint8_t>> blobs = {},
                                  std::span<const TableBlobRef> table = {});

// The version field of an encoded frame (answers to a version-1 session are
// re-stamped; a frame with a blob table cannot be, and throws
// std::logic_error).
void set_frame_version(std::vector<uint8_t>& frame, uint16_t version);

struct FrameLimits {
  uint32_t max_payload_bytes = 1u << 20;   // FlatBuffers part
  uint64_t max_frame_bytes = 1u << 20;     // header + payload + blobs
  bool accept_blobs = false;               // server side: requests never carry blobs
};

// Incremental decoder. Usage:
//   dec.feed(bytes);
//   while (auto f = dec.next()) handle(*f);
//   if (dec.error()) reply(*dec.error()) and close.
class FrameDecoder {
 public:
  explicit FrameDecoder(FrameLimits limits = {}) : limits_(limits) {}

  // Appends bytes. After an error, further bytes are ignored.
  void feed(std::span<const uint8_t> bytes);
  // The next complete frame, or nullopt (need more bytes, or error()).
  std::optional<Frame> next();
  // Set once a header or length was rejected; sticky.
  const std::optional<ProtocolError>& error() const { return error_; }
  // Request id of the header being rejected, if it got that far (0 otherwise).
  uint64_t error_request_id() const { return error_request_id_; }
  // Bytes buffered but not yet returned as a frame (a truncated frame at EOF
  // leaves this > 0).
  size_t buffered() const { return buffer_.size() - consumed_; }
  // How many more bytes the decoder wants before it can make progress.
  size_t wanted() const;
  const FrameLimits& limits() const { return limits_; }

 private:
  bool check_header(const FrameHeader& h);
  FrameLimits limits_;
  std::vector<uint8_t> buffer_;
  size_t consumed_ = 0;
  std::optional<FrameHeader> header_;  // parsed, validated header of the frame in progress
  std::optional<ProtocolError> error_;
  uint64_t error_request_id_ = 0;
};

}  // namespace protocol
