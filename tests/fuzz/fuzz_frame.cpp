// libFuzzer target: the incremental frame decoder + every payload verifier
// and value check (protocol/frame.hpp, protocol/messages.hpp). Build with
// clang and -DSSDF_FUZZ=ON; run e.g. `fuzz_frame -max_total_time=60`.
// The first input byte chooses the feed chunk size, so the incremental
// paths (header split across reads) are covered as well as whole frames.
#include <protocol/frame.hpp>
#include <protocol/messages.hpp>

#include <cstddef>
#include <cstdint>
#include <cstdlib>

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  if (size == 0) return 0;
  const size_t chunk = 1 + data[0] % 64;
  ++data;
  --size;
  for (bool blobs : {false, true}) {
    protocol::FrameDecoder dec(protocol::FrameLimits{1u << 16, 1u << 18, blobs});
    for (size_t at = 0; at < size; at += chunk) {
      dec.feed(std::span<const uint8_t>(data + at, std::min(chunk, size - at)));
      while (auto f = dec.next()) {
        protocol::ProtocolError e = protocol::decode_any(*f);
        // A typed error always carries a message.
        if (e.code != protocol::ErrorCode::None && e.message.empty()) std::abort();
      }
      if (dec.error() && (dec.error()->code == protocol::ErrorCode::None || dec.error()->message.empty()))
        std::abort();
    }
  }
  return 0;
}
