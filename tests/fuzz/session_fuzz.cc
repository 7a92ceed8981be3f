// libFuzzer target: the daemon's handling of every client message. The input is what a robot
// writes on its connection: bytes cut into frames by DecodeFrame exactly as
// infer/server/connection.cc does, each payload given to sed::Session::OnFrame (protobuf parsing
// included), a bad length or a stream ending inside a frame turned into Session::Fail, and a
// session still open at the end shut down (SIGTERM). The model is testing::FakeModel
// (tests/infer/daemon_test_util.h): a scorer that reads every value of every window but costs no
// LibTorch, so exec/s measures the protocol layer.
//
// The session runs with small limits (frame size, samples per block, errors per session) so that
// inputs of a few KB cross every one of them, and its output is checked as the connection would
// send it: every reply must fit in one frame (AppendFrame) and parse back, nothing follows a
// Goodbye, decisions come one per block in order with p in [0, 1], and the counters agree. A second
// session fed the same frames through the general ClientMessage parse must reply the same.

#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <vector>

#include "sedmon/frame_codec.h"
#include "sedmon/session.h"
#include "tests/infer/daemon_test_util.h"

namespace {

// Large enough for the Welcome (schema names), small enough that libFuzzer's inputs cross it.
constexpr uint32_t kFuzzMaxFrameBytes = 4096;
// 20 samples per 500 ms block and 50 errors: the defaults (1000 and 1000) need ~10 KB of input.
constexpr uint32_t kFuzzMaxSamplesPerSecond = 40;
constexpr uint32_t kFuzzMaxErrors = 50;

[[noreturn]] void Fail(const char* what, const sed::v1::ServerMessage* m = nullptr) {
  std::fprintf(stderr, "session_fuzz: contract broken: %s\n", what);
  if (m != nullptr) std::fprintf(stderr, "%s\n", m->ShortDebugString().substr(0, 2000).c_str());
  std::abort();
}

struct Checker {
  bool goodbye = false;
  bool have_decision = false;
  double last_t = 0;
  uint64_t decisions = 0, errors = 0;

  void Check(const sed::Session& session, const std::vector<sed::v1::ServerMessage>& out) {
    for (const sed::v1::ServerMessage& m : out) {
      if (goodbye) Fail("a reply after Goodbye", &m);
      std::string frame;
      if (!sed::AppendFrame(m, &frame, kFuzzMaxFrameBytes))
        Fail("a reply larger than the session's max_frame_bytes: the connection drops it", &m);
      // What the client will do with it: a reply that does not parse (a proto3 string that is not
      // UTF-8, say) is lost to every client.
      sed::Frame f;
      std::string error;
      const auto* bytes = reinterpret_cast<const uint8_t*>(frame.data());
      sed::v1::ServerMessage back;
      if (sed::DecodeFrame(bytes, bytes + frame.size(), &f, &error, kFuzzMaxFrameBytes) !=
              sed::DecodeResult::kGood ||
          f.consumed != frame.size() || !back.ParseFromArray(f.payload, static_cast<int>(f.size)))
        Fail("a reply that does not decode as a ServerMessage", &m);
      switch (m.kind_case()) {
        case sed::v1::ServerMessage::kDecision: {
          const sed::v1::Decision& d = m.decision();
          if (!(d.p_sed() >= 0.0f && d.p_sed() <= 1.0f)) Fail("p_sed outside [0, 1]", &m);
          if (!(d.missing_fraction() >= 0.0f && d.missing_fraction() <= 1.0f))
            Fail("missing_fraction outside [0, 1]", &m);
          if (!std::isfinite(d.t())) Fail("decision t not finite", &m);
          if (have_decision && d.t() != last_t + sed::kBlockSeconds)
            Fail("decisions are not one per block in order", &m);
          have_decision = true;
          last_t = d.t();
          ++decisions;
          break;
        }
        case sed::v1::ServerMessage::kError:
          ++errors;
          break;
        case sed::v1::ServerMessage::kGoodbye:
          goodbye = true;
          if (!session.closed()) Fail("Goodbye from an open session", &m);
          if (m.goodbye().decisions_sent() != decisions) Fail("Goodbye miscounts decisions", &m);
          break;
        case sed::v1::ServerMessage::kWelcome:
          break;
        case sed::v1::ServerMessage::kNotice: {
          const sed::v1::StreamNotice& n = m.notice();
          if (n.stream() < sed::v1::STREAM_ROBOT || n.stream() > sed::v1::STREAM_DIALOG)
            Fail("a notice about no stream", &m);
          if (n.kind() == sed::v1::StreamNotice::KIND_UNSPECIFIED) Fail("a notice of no kind", &m);
          if (!std::isfinite(n.t()) || n.count() == 0)
            Fail("a notice without its time or count", &m);
          break;
        }
        default:
          Fail("a reply with no kind set", &m);
      }
    }
    if (session.closed() && !goodbye) Fail("closed without Goodbye");
    if (session.decisions_sent() != decisions) Fail("decisions_sent disagrees with the replies");
    if (session.errors_sent() != errors) Fail("errors_sent disagrees with the replies");
    if (errors > kFuzzMaxErrors) Fail("more errors than max_errors");
  }
};

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  static const std::shared_ptr<const sed::ServedModel> model = sed::testing::FakeModel();
  int64_t now = 0;
  sed::SessionOptions options;
  options.max_frame_bytes = kFuzzMaxFrameBytes;
  options.max_samples_per_second = kFuzzMaxSamplesPerSecond;
  options.max_errors = kFuzzMaxErrors;
  options.now_us = [&now] { return now; };
  sed::Session session([] { return model; }, options);
  // The same frames through the general path (ClientMessage::ParseFromArray, then OnMessage): the
  // replies must be the same, byte for byte, which checks OnFrame's shortcut for samples-only
  // frames (parsed into a reused Samples) against the parse it stands for.
  sed::Session reference([] { return model; }, options);
  Checker checker;
  std::vector<sed::v1::ServerMessage> out, reference_out;

  const uint8_t* at = data;
  const uint8_t* const end = data + size;
  while (!session.closed()) {
    out.clear();
    reference_out.clear();
    sed::Frame frame;
    std::string error;
    const sed::DecodeResult r = sed::DecodeFrame(at, end, &frame, &error, kFuzzMaxFrameBytes);
    if (r == sed::DecodeResult::kNeedMore) {
      if (at != end) {
        session.Fail(sed::v1::Error::BAD_FRAME, "connection ended inside a frame", &out);
        reference.Fail(sed::v1::Error::BAD_FRAME, "connection ended inside a frame",
                       &reference_out);
      } else {
        session.Shutdown(&out);
        reference.Shutdown(&reference_out);
      }
    } else if (r == sed::DecodeResult::kBad) {
      session.Fail(sed::v1::Error::BAD_FRAME, error, &out);
      reference.Fail(sed::v1::Error::BAD_FRAME, error, &reference_out);
    } else {
      now += 1000;
      session.OnFrame(frame.payload, frame.size, /*received_us=*/now, &out);
      sed::v1::ClientMessage message;
      if (message.ParseFromArray(frame.payload, static_cast<int>(frame.size)))
        reference.OnMessage(message, now, &reference_out);
      else
        reference.OnFrame(frame.payload, frame.size, now, &reference_out);  // BAD_FRAME
      at += frame.consumed;
    }
    checker.Check(session, out);
    if (out.size() != reference_out.size())
      Fail("OnFrame and ClientMessage parsing reply differently");
    for (size_t i = 0; i < out.size(); ++i) {
      if (out[i].SerializeAsString() != reference_out[i].SerializeAsString())
        Fail("OnFrame and ClientMessage parsing reply differently", &out[i]);
    }
    if (session.closed() != reference.closed() ||
        session.samples_received() != reference.samples_received() ||
        session.samples_rejected() != reference.samples_rejected() ||
        session.frames() != reference.frames())
      Fail("OnFrame and ClientMessage parsing count differently");
  }
  return 0;
}
