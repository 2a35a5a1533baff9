// Framing: explicit little-endian header codec and the incremental decoder.
#include <protocol/frame.hpp>

#include <algorithm>
#include <cstdio>
#include <cstring>
#include <stdexcept>

namespace protocol {

namespace {
void put16(uint8_t* p, uint16_t v) {
  p[0] = uint8_t(v);
  p[1] = uint8_t(v >> 8);
}
void put32(uint8_t* p, uint32_t v) {
  for (int i = 0; i < 4; ++i) p[i] = uint8_t(v >> (8 * i));
}
void put64(uint8_t* p, uint64_t v) {
  for (int i = 0; i < 8; ++i) p[i] = uint8_t(v >> (8 * i));
}
uint16_t get16(const uint8_t* p) { return uint16_t(p[0] | (p[1] << 8)); }
uint32_t get32(const uint8_t* p) {
  uint32_t v = 0;
  for (int i = 3; i >= 0; --i) v = (v << 8) | p[i];
  return v;
}
uint64_t get64(const uint8_t* p) {
  uint64_t v = 0;
  for (int i = 7; i >= 0; --i) v = (v << 8) | p[i];
  return v;
}
}  // namespace

const char* to_string(ErrorCode code) {
  switch (code) {
    case ErrorCode::None: return "none";
    case ErrorCode::BadMagic: return "bad_magic";
    case ErrorCode::VersionMismatch: return "version_mismatch";
    case ErrorCode::FrameTooLarge: return "frame_too_large";
    case ErrorCode::Truncated: return "truncated";
    case ErrorCode::VerifierFailed: return "verifier_failed";
    case ErrorCode::InvalidValue: return "invalid_value";
    case ErrorCode::UnknownMessage: return "unknown_message";
    case ErrorCode::UnknownObject: return "unknown_object";
    case ErrorCode::Unauthenticated: return "unauthenticated";
    case ErrorCode::BadToken: return "bad_token";
    case ErrorCode::Unsupported: return "unsupported";
    case ErrorCode::Superseded: return "superseded";
    case ErrorCode::Cancelled: return "cancelled";
    case ErrorCode::DeadlineExceeded: return "deadline_exceeded";
    case ErrorCode::QueueFull: return "queue_full";
    case ErrorCode::TooManySessions: return "too_many_sessions";
    case ErrorCode::ShuttingDown: return "shutting_down";
    case ErrorCode::Internal: return "internal";
    case ErrorCode::BadFlags: return "bad_flags";
    case ErrorCode::DuplicateRequestId: return "duplicate_request_id";
    case ErrorCode::NotFound: return "not_found";
    case ErrorCode::DataError: return "data_error";
  }
  return "unknown_error_code";
}

const char* to_string(MessageType type) {
  switch (type) {
    case MessageType::Hello: return "hello";
    case MessageType::Welcome: return "welcome";
    case MessageType::Error: return "error";
    case MessageType::SceneInfoRequest: return "scene_info_request";
    case MessageType::SceneInfo: return "scene_info";
    case MessageType::RenderRequest: return "render_request";
    case MessageType::RenderResult: return "render_result";
    case MessageType::SetObjectTransform: return "set_object_transform";
    case MessageType::SetAnimationTime: return "set_animation_time";
    case MessageType::Ack: return "ack";
    case MessageType::PointQuery: return "point_query";
    case MessageType::PointQueryResult: return "point_query_result";
    case MessageType::Cancel: return "cancel";
    case MessageType::CancelResult: return "cancel_result";
    case MessageType::StatsRequest: return "stats_request";
    case MessageType::Stats: return "stats";
    case MessageType::ClearanceRequest: return "clearance_request";
    case MessageType::ClearanceProgress: return "clearance_progress";
    case MessageType::ClearanceResult: return "clearance_result";
  }
  return "unknown";
}

bool is_known(uint16_t type) {
  switch (MessageType(type)) {
    case MessageType::Hello: case MessageType::Welcome: case MessageType::Error:
    case MessageType::SceneInfoRequest: case MessageType::SceneInfo: case MessageType::RenderRequest:
    case MessageType::RenderResult: case MessageType::SetObjectTransform: case MessageType::SetAnimationTime:
    case MessageType::Ack: case MessageType::PointQuery: case MessageType::PointQueryResult:
    case MessageType::Cancel: case MessageType::CancelResult: case MessageType::StatsRequest:
    case MessageType::Stats: case MessageType::ClearanceRequest: case MessageType::ClearanceProgress:
    case MessageType::ClearanceResult:
      return true;
  }
  return false;
}

bool is_request(MessageType type) {
  switch (type) {
    case MessageType::Hello: case MessageType::SceneInfoRequest: case MessageType::RenderRequest:
    case MessageType::SetObjectTransform: case MessageType::SetAnimationTime: case MessageType::PointQuery:
    case MessageType::Cancel: case MessageType::StatsRequest: case MessageType::ClearanceRequest:
      return true;
    default:
      return false;
  }
}

bool may_carry_blobs(MessageType type) { return type == MessageType::RenderResult; }

void encode_header(const FrameHeader& h, uint8_t out[kHeaderSize]) {
  put32(out + 0, h.magic);
  put16(out + 4, h.version);
  put16(out + 6, h.type);
  put32(out + 8, h.flags);
  put32(out + 12, h.payload_length);
  put64(out + 16, h.request_id);
  for (int i = 0; i < kMaxBlobs; ++i) put32(out + 24 + 4 * i, h.blob_length[i]);
  put32(out + 36, h.table_length);
}

FrameHeader decode_header(const uint8_t in[kHeaderSize]) {
  FrameHeader h;
  h.magic = get32(in + 0);
  h.version = get16(in + 4);
  h.type = get16(in + 6);
  h.flags = get32(in + 8);
  h.payload_length = get32(in + 12);
  h.request_id = get64(in + 16);
  for (int i = 0; i < kMaxBlobs; ++i) h.blob_length[i] = get32(in + 24 + 4 * i);
  h.table_length = get32(in + 36);
  return h;
}

std::vector<uint8_t> encode_frame(MessageType type, uint64_t request_id, std::span<const uint8_t> payload,
                                  std::span<const std::span<const uint8_t>> blobs, std::span<const TableBlobRef> table) {
  FrameHeader h;
  h.type = uint16_t(type);
  h.request_id = request_id;
  h.payload_length = uint32_t(payload.size());
  size_t total = kHeaderSize + payload.size();
  for (size_t i = 0; i < blobs.size() && i < size_t(kMaxBlobs); ++i) {
    h.blob_length[i] = uint32_t(blobs[i].size());
    total += blobs[i].size();
  }
  if (!table.empty()) {
    h.flags = kFlagBlobTable;
    uint64_t t = 4 + 8 * uint64_t(table.size());
    for (const TableBlobRef& b : table) t += b.bytes.size();
    h.table_length = uint32_t(t);
    total += size_t(t);
  }
  std::vector<uint8_t> out(total);
  encode_header(h, out.data());
  size_t at = kHeaderSize;
  if (!payload.empty()) std::memcpy(out.data() + at, payload.data(), payload.size());
  at += payload.size();
  for (size_t i = 0; i < blobs.size() && i < size_t(kMaxBlobs); ++i) {
    if (!blobs[i].empty()) std::memcpy(out.data() + at, blobs[i].data(), blobs[i].size());
    at += blobs[i].size();
  }
  if (!table.empty()) {
    put32(out.data() + at, uint32_t(table.size()));
    at += 4;
    for (const TableBlobRef& b : table) {
      put16(out.data() + at, uint16_t(b.kind));
      put16(out.data() + at + 2, 0);
      put32(out.data() + at + 4, uint32_t(b.bytes.size()));
      at += 8;
    }
    for (const TableBlobRef& b : table) {
      if (!b.bytes.empty()) std::memcpy(out.data() + at, b.bytes.data(), b.bytes.size());
      at += b.bytes.size();
    }
  }
  return out;
}

void set_frame_version(std::vector<uint8_t>& frame, uint16_t version) {
  if (frame.size() < kHeaderSize) throw std::logic_error("set_frame_version: not a frame");
  if (version < 2 && get32(frame.data() + 8) != 0)
    throw std::logic_error("set_frame_version: a frame with a blob table needs version 2");
  put16(frame.data() + 4, version);
}

bool FrameDecoder::check_header(const FrameHeader& h) {
  auto fail = [&](ErrorCode code, std::string msg) {
    error_ = ProtocolError{code, std::move(msg)};
    error_request_id_ = h.magic == kMagic ? h.request_id : 0;
    return false;
  };
  if (h.magic != kMagic) {
    char buf[64];
    std::snprintf(buf, sizeof buf, "bad magic 0x%08x (expected 0x%08x \"SSDF\")", h.magic, kMagic);
    return fail(ErrorCode::BadMagic, buf);
  }
  if (h.version < kMinProtocolVersion || h.version > kProtocolVersion)
    return fail(ErrorCode::VersionMismatch, "protocol version mismatch: peer sent version " +
                                                std::to_string(h.version) + ", this side speaks versions " +
                                                std::to_string(kMinProtocolVersion) + " to " +
                                                std::to_string(kProtocolVersion));
  if (!is_known(h.type)) return fail(ErrorCode::UnknownMessage, "unknown message type " + std::to_string(h.type));
  const uint32_t allowed_flags = h.version >= 2 ? kFlagBlobTable : 0u;
  if ((h.flags & ~allowed_flags) != 0) {
    char buf[64];
    std::snprintf(buf, sizeof buf, "unknown header flags 0x%08x", h.flags);
    return fail(ErrorCode::BadFlags, buf);
  }
  if (!(h.flags & kFlagBlobTable) && h.table_length != 0)
    return fail(ErrorCode::BadFlags, "reserved header field is not zero (no blob table flagged)");
  if ((h.flags & kFlagBlobTable) && h.table_length < 4)
    return fail(ErrorCode::FrameTooLarge, "blob table of " + std::to_string(h.table_length) + " bytes is too short");
  if (h.payload_length > limits_.max_payload_bytes)
    return fail(ErrorCode::FrameTooLarge, "payload of " + std::to_string(h.payload_length) +
                                              " bytes exceeds the limit of " +
                                              std::to_string(limits_.max_payload_bytes));
  const uint64_t blobs = uint64_t(h.blob_length[0]) + h.blob_length[1] + h.blob_length[2] + h.table_length;
  if (blobs > 0 && (!limits_.accept_blobs || !may_carry_blobs(MessageType(h.type))))
    return fail(ErrorCode::FrameTooLarge, std::string("a ") + to_string(MessageType(h.type)) +
                                              " frame may not carry blobs (" + std::to_string(blobs) + " bytes)");
  const uint64_t total = kHeaderSize + h.body_length();
  if (total > limits_.max_frame_bytes)
    return fail(ErrorCode::FrameTooLarge, "frame of " + std::to_string(total) + " bytes exceeds the limit of " +
                                              std::to_string(limits_.max_frame_bytes));
  return true;
}

void FrameDecoder::feed(std::span<const uint8_t> bytes) {
  if (error_ || bytes.empty()) return;
  // Compact before growing so the buffer holds at most one frame plus what
  // arrived with it.
  if (consumed_ > 0 && consumed_ == buffer_.size()) {
    buffer_.clear();
    consumed_ = 0;
  } else if (consumed_ > (64u << 10) && consumed_ * 2 > buffer_.size()) {
    buffer_.erase(buffer_.begin(), buffer_.begin() + std::ptrdiff_t(consumed_));
    consumed_ = 0;
  }
  buffer_.insert(buffer_.end(), bytes.begin(), bytes.end());
}

size_t FrameDecoder::wanted() const {
  if (error_) return 0;
  const size_t have = buffer_.size() - consumed_;
  if (!header_) return have >= kHeaderSize ? 0 : kHeaderSize - have;
  const uint64_t need = kHeaderSize + header_->body_length();
  return have >= need ? 0 : size_t(need - have);
}

std::optional<Frame> FrameDecoder::next() {
  if (error_) return std::nullopt;
  const size_t have = buffer_.size() - consumed_;
  if (!header_) {
    if (have < kHeaderSize) {
      // Reject a wrong magic as soon as its 4 bytes are here: a peer that
      // speaks something else (HTTP, TLS) gets an answer without waiting.
      if (have >= 4) {
        FrameHeader probe;
        probe.magic = uint32_t(buffer_[consumed_]) | uint32_t(buffer_[consumed_ + 1]) << 8 |
                      uint32_t(buffer_[consumed_ + 2]) << 16 | uint32_t(buffer_[consumed_ + 3]) << 24;
        if (probe.magic != kMagic) check_header(probe);
      }
      return std::nullopt;
    }
    FrameHeader h = decode_header(buffer_.data() + consumed_);
    if (!check_header(h)) return std::nullopt;
    header_ = h;
  }
  const uint64_t need = kHeaderSize + header_->body_length();
  if (have < need) return std::nullopt;
  // Lengths were checked against the limits above: these allocations are bounded.
  Frame f;
  f.header = *header_;
  const uint8_t* p = buffer_.data() + consumed_ + kHeaderSize;
  f.payload.assign(p, p + header_->payload_length);
  p += header_->payload_length;
  for (int i = 0; i < kMaxBlobs; ++i) {
    f.blobs[i].assign(p, p + header_->blob_length[i]);
    p += header_->blob_length[i];
  }
  if (header_->flags & kFlagBlobTable) {
    // The table's own lengths are the peer's: each is checked against what
    // the header announced before anything is copied.
    const uint8_t* end = p + header_->table_length;
    auto table_error = [&](const std::string& msg) {
      error_ = ProtocolError{ErrorCode::FrameTooLarge, "blob table: " + msg};
      error_request_id_ = header_->request_id;
      header_.reset();
      return std::nullopt;
    };
    const uint32_t count = get32(p);
    p += 4;
    if (count > kMaxTableBlobs) return table_error(std::to_string(count) + " entries exceed " + std::to_string(kMaxTableBlobs));
    if (uint64_t(end - p) < uint64_t(count) * 8) return table_error("entries run past the table");
    uint64_t sum = 0;
    for (uint32_t i = 0; i < count; ++i) sum += get32(p + 8 * i + 4);
    if (sum != uint64_t(end - p) - uint64_t(count) * 8) return table_error("lengths do not add up to the table");
    const uint8_t* data = p + 8 * count;
    for (uint32_t i = 0; i < count; ++i) {
      TableBlob b;
      b.kind = BlobKind(get16(p + 8 * i));
      const uint32_t len = get32(p + 8 * i + 4);
      b.bytes.assign(data, data + len);
      data += len;
      f.table.push_back(std::move(b));
    }
  }
  consumed_ += size_t(need);
  header_.reset();
  return f;
}

}  // namespace protocol
