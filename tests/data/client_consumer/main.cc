// Builds a hello frame with the installed client library and decodes it again.
#include <cstdio>
#include <string>

#include "infer/client.h"
#include "infer/frame_codec.h"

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
  if (!sed::ParseHostPort("127.0.0.1:7450", &host, &port, &error) || port != 7450) return 4;
  sed::Client client;  // not connected: no daemon needed here
  std::printf("consumer ok: %s, max frame %u bytes\n", back.hello().robot_id().c_str(),
              sed::kMaxFrameBytes);
  return 0;
}
