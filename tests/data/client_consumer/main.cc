// Builds a hello frame with the installed client library and decodes it again.
#include <cstdio>
#include <string>

#include "sedmon/client.h"
#include "sedmon/frame_codec.h"
#include "sedmon/reconnecting_client.h"

// The client package brings no LibTorch: its usage requirements must not carry LibTorch's include
// path (where <torch/torch.h> lives) into a robot project.
#if __has_include(<torch/torch.h>)
#error "the installed sedmon client put LibTorch's include path on this consumer"
#endif

int main() {
  sed::v1::ClientMessage m;
  m.mutable_hello()->set_protocol_version(1);
  m.mutable_hello()->set_robot_id("consumer");
  std::string bytes;
  if (!sed::AppendFrame(m, &bytes)) return 1;
  sed::Frame frame;
  std::string error;
  const auto* begin = reinterpret_cast<const uint8_t*>(bytes.data());
  if (sed::DecodeFrame(begin, begin + bytes.size(), &frame, &error) != sed::DecodeResult::kGood)
    return 2;
  sed::v1::ClientMessage back;
  if (!back.ParseFromArray(frame.payload, static_cast<int>(frame.size))) return 3;
  std::string host;
  uint16_t port = 0;
  if (!sed::ParseHostPort("127.0.0.1:7450", &host, &port).ok() || port != 7450) return 4;
  // The installed client reports on sed::Status: nothing listens on port 1 of loopback.
  sed::Status refused = sed::Client().Connect("127.0.0.1", 1, /*timeout_ms=*/2000);
  if (refused.ok() || refused.code() != sed::StatusCode::kIoError) return 5;
  // The reconnecting client too; its first Connect is never retried.
  sed::ReconnectPolicy policy;
  policy.max_attempts = 3;
  sed::ReconnectingClient reconnecting({}, policy);
  refused = reconnecting.Connect("127.0.0.1", 1, /*timeout_ms=*/2000);
  if (refused.ok() || refused.code() != sed::StatusCode::kIoError) return 6;
  sed::Client client;  // not connected: no daemon needed here
  std::printf("consumer ok: %s, max frame %u bytes\n", back.hello().robot_id().c_str(),
              sed::kMaxFrameBytes);
  return 0;
}
