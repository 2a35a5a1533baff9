// Private to protocol/src/messages_*.cpp: the FlatBuffers plumbing shared by
// the encoders (messages_encode.cpp) and the decoders (messages_decode.cpp):
// frame finishing, root verification, Vec3 and little-endian blob
// conversions, id-list checks.
#pragma once

#include <protocol/messages.hpp>

#include "ssdf_generated.h"

#include <flatbuffers/flatbuffers.h>

#include <bit>
#include <cmath>
#include <cstring>
#include <string>
#include <variant>
#include <vector>

namespace protocol::messages_detail {

namespace fb = flatbuffers;
namespace w = ssdf::wire;

// ---- helpers ---------------------------------------------------------------
inline std::vector<uint8_t> finish(fb::FlatBufferBuilder& b, MessageType type, uint64_t id,
                                   std::span<const std::span<const uint8_t>> blobs = {}) {
  return encode_frame(type, id, std::span<const uint8_t>(b.GetBufferPointer(), b.GetSize()), blobs);
}

inline w::Vec3 to_wire(const Vec3& v) { return w::Vec3(v[0], v[1], v[2]); }
inline Vec3 from_wire(const w::Vec3* v) { return v ? Vec3{v->x(), v->y(), v->z()} : Vec3{0, 0, 0}; }

inline ProtocolError invalid(std::string msg) { return ProtocolError{ErrorCode::InvalidValue, std::move(msg)}; }

// Verifies the payload as a T root and returns it, or an error. The header's
// type must match the decoder that was called (a caller bug otherwise, but a
// peer can trigger it through dispatch tables, so it is an error, not an assert).
template <class T>
std::variant<const T*, ProtocolError> verified(const Frame& f, MessageType expected) {
  if (f.type() != expected)
    return ProtocolError{ErrorCode::UnknownMessage, std::string("expected a ") + to_string(expected) + " frame, got " +
                                                        to_string(f.type())};
  if (f.payload.empty())
    return ProtocolError{ErrorCode::VerifierFailed, std::string(to_string(expected)) + ": empty payload"};
  // Depth and table-count limits bound the verifier's own work on hostile
  // input (FlatBuffers' defaults are 64 and 1,000,000).
  fb::Verifier v(f.payload.data(), f.payload.size(), /*max_depth=*/16, /*max_tables=*/1u << 20);
  if (!v.VerifyBuffer<T>(nullptr))
    return ProtocolError{ErrorCode::VerifierFailed,
                         std::string(to_string(expected)) + ": payload of " + std::to_string(f.payload.size()) +
                             " bytes fails the FlatBuffers verifier"};
  if (f.header.body_length() != f.payload.size() && !may_carry_blobs(expected))
    return ProtocolError{ErrorCode::InvalidValue, std::string(to_string(expected)) + ": unexpected blobs"};
  return fb::GetRoot<T>(f.payload.data());
}

template <class Out, class T>
bool unwrap(std::variant<const T*, ProtocolError>& r, Decoded<Out>& out, const T*& root) {
  if (r.index() == 1) {
    out.v.template emplace<1>(std::get<1>(r));
    return false;
  }
  root = std::get<0>(r);
  return true;
}

inline std::string str(const fb::String* s) { return s ? s->str() : std::string(); }

// Messages without fields (scene-info request, ack, stats request): only the
// frame type and a verifiable empty table matter.
template <class Create>
std::vector<uint8_t> encode_empty(uint64_t id, MessageType type, Create create) {
  fb::FlatBufferBuilder b(64);
  b.Finish(create(b));
  return finish(b, type, id);
}

template <class Wire, class Msg>
Decoded<Msg> decode_empty(const Frame& f, MessageType type) {
  Decoded<Msg> out;
  auto r = verified<Wire>(f, type);
  const Wire* h;
  if (!unwrap(r, out, h)) return out;
  out.v = Msg{};
  return out;
}

inline bool finite3(const Vec3& v) { return std::isfinite(v[0]) && std::isfinite(v[1]) && std::isfinite(v[2]); }

inline std::vector<uint32_t> ids(const fb::Vector<uint32_t>* v) {
  std::vector<uint32_t> out;
  if (v) out.assign(v->begin(), v->end());
  return out;
}

inline ProtocolError check_ids(const char* field, const std::vector<uint32_t>& v, const Limits& limits) {
  if (v.size() > limits.max_id_list)
    return invalid(std::string(field) + ": " + std::to_string(v.size()) + " ids exceed the limit of " +
                   std::to_string(limits.max_id_list));
  for (uint32_t id : v)
    if (id == 0) return invalid(std::string(field) + ": object id 0 is reserved for \"none\"");
  return {};
}

// Little-endian blobs <-> host arrays.
template <class T>
std::vector<uint8_t> to_le_bytes(const std::vector<T>& v) {
  static_assert(sizeof(T) == 4);
  std::vector<uint8_t> out(v.size() * 4);
  if constexpr (std::endian::native == std::endian::little) {
    if (!v.empty()) std::memcpy(out.data(), v.data(), out.size());
  } else {
    for (size_t i = 0; i < v.size(); ++i) {
      uint32_t u;
      std::memcpy(&u, &v[i], 4);
      for (int k = 0; k < 4; ++k) out[4 * i + k] = uint8_t(u >> (8 * k));
    }
  }
  return out;
}
template <class T>
std::vector<T> from_le_bytes(const std::vector<uint8_t>& b) {
  static_assert(sizeof(T) == 4);
  std::vector<T> out(b.size() / 4);
  if constexpr (std::endian::native == std::endian::little) {
    if (!out.empty()) std::memcpy(out.data(), b.data(), out.size() * 4);
  } else {
    for (size_t i = 0; i < out.size(); ++i) {
      uint32_t u = uint32_t(b[4 * i]) | uint32_t(b[4 * i + 1]) << 8 | uint32_t(b[4 * i + 2]) << 16 |
                   uint32_t(b[4 * i + 3]) << 24;
      std::memcpy(&out[i], &u, 4);
    }
  }
  return out;
}

}  // namespace protocol::messages_detail
