#include "sedmon/session.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <limits>

#include "sedmon/frame_codec.h"
#include "sedmon/window.h"
#include "tests/infer/daemon_test_util.h"

namespace sed {
namespace {

using testing::AddSample;
using testing::FakeModel;
using testing::HelloMessage;

class SessionTest : public ::testing::Test {
 protected:
  explicit SessionTest() : model_(FakeModel()) { Reset(Options()); }

  // Blocks close as soon as the clock passes them (the decision counts below assume it); the
  // lateness tests set their own.
  static SessionOptions Options() {
    SessionOptions o;
    o.lateness_seconds = 0;
    return o;
  }

  void Reset(SessionOptions options) {
    int64_t* now = &now_us_;
    options.now_us = [now] { return *now; };
    session_ = std::make_unique<Session>([this] { return model_; }, options);
  }
  std::vector<v1::ServerMessage> Send(const v1::ClientMessage& m) {
    std::vector<v1::ServerMessage> out;
    session_->OnMessage(m, now_us_, &out);
    return out;
  }
  std::vector<v1::ServerMessage> SendSamples(const v1::Samples& s) {
    v1::ClientMessage m;
    *m.mutable_samples() = s;
    return Send(m);
  }
  void Open() {
    auto out = Send(HelloMessage());
    ASSERT_EQ(out.size(), 1u);
    ASSERT_TRUE(out[0].has_welcome());
  }
  static v1::Error OnlyError(const std::vector<v1::ServerMessage>& out) {
    v1::Error none;
    for (const auto& m : out)
      if (m.has_error()) return m.error();
    ADD_FAILURE() << "no error in " << out.size() << " messages";
    return none;
  }

  std::shared_ptr<const ServedModel> model_;
  int64_t now_us_ = 1000;
  std::unique_ptr<Session> session_;
};

TEST_F(SessionTest, HelloGetsWelcomeWithSchemaAndLimits) {
  auto out = Send(HelloMessage());
  ASSERT_EQ(out.size(), 1u);
  const v1::Welcome& w = out[0].welcome();
  EXPECT_EQ(w.protocol_version(), 1u);
  EXPECT_EQ(w.model_id(), "fake-tau1-eta0.5");
  EXPECT_DOUBLE_EQ(w.tau(), 1.0);
  EXPECT_DOUBLE_EQ(w.eta(), 0.5);
  EXPECT_DOUBLE_EQ(w.block_seconds(), 0.5);
  EXPECT_DOUBLE_EQ(w.threshold(), 0.6);
  ASSERT_EQ(w.schema_size(), 4);
  EXPECT_EQ(w.schema(0).values_size(), 7);
  EXPECT_EQ(w.schema(1).values(0), "gaze_yaw");
  EXPECT_EQ(w.limits().max_frame_bytes(), kMaxFrameBytes);
  EXPECT_EQ(w.limits().max_queued_messages(), kMaxQueuedMessages);
  EXPECT_EQ(session_->robot_id(), "pepper-1");
}

TEST_F(SessionTest, OneDecisionPerClosedBlockOnceAWindowIsFull) {
  Open();
  // Samples every 0.1 s over [0, 5): blocks 0..9; tau 1 s = 3 blocks.
  int decisions = 0;
  std::vector<double> ts;
  for (const auto& m : testing::RobotStream(0, 5, 0.1)) {
    for (const auto& r : Send(m)) {
      ASSERT_FALSE(r.has_error()) << r.error().message();
      if (r.has_decision()) {
        ++decisions;
        ts.push_back(r.decision().t());
        EXPECT_DOUBLE_EQ(r.decision().t_label(), r.decision().t() - 0.5);
        EXPECT_EQ(r.decision().label(), r.decision().p_sed() >= 0.6 ? 1u : 0u);
      }
    }
  }
  // The last sample (4.9) closed blocks 0..8; block 9 [4.5, 5) stays open until EndSession.
  EXPECT_EQ(decisions, 9 - 3 + 1);
  v1::ClientMessage end;
  end.mutable_end();
  auto out = Send(end);
  ASSERT_EQ(out.size(), 2u);  // the decision of block 9, then goodbye
  EXPECT_DOUBLE_EQ(out[0].decision().t(), 4.5);
  EXPECT_EQ(out[1].goodbye().decisions_sent(), 8u);
  EXPECT_EQ(out[1].goodbye().samples_received(), 50u);
  EXPECT_TRUE(session_->closed());
  EXPECT_DOUBLE_EQ(ts.front(), 1.0);  // window of blocks 0, 1, 2 ends at block 2 (t = 1.0)
}

// A window whose p(SED) is exactly the threshold (the fake scorer gives sigmoid(0) = 0.5 for an
// all-zero window) is labelled by the model's tie rule, which the Welcome names.
TEST_F(SessionTest, TheTieRuleLabelsAWindowAtTheThreshold) {
  for (TieRule rule : {TieRule::kSed, TieRule::kEngaged}) {
    auto m = std::make_shared<ServedModel>(*FakeModel());
    m->info.threshold = 0.5;
    m->info.tie_rule = rule;
    model_ = m;
    Reset(Options());
    auto welcome = Send(HelloMessage());
    ASSERT_EQ(welcome.size(), 1u);
    EXPECT_EQ(welcome[0].welcome().tie_rule(), TieRuleName(rule));
    v1::ClientMessage samples;
    for (int i = 0; i < 60; ++i)
      AddSample(samples.mutable_samples(), v1::STREAM_ROBOT, 0.05 * i, 0.0f);
    int decisions = 0;
    for (const auto& r : Send(samples)) {
      if (!r.has_decision()) continue;
      ++decisions;
      ASSERT_EQ(r.decision().p_sed(), 0.5f);
      EXPECT_EQ(r.decision().label(), rule == TieRule::kSed ? 1u : 0u) << TieRuleName(rule);
    }
    EXPECT_GT(decisions, 0);
  }
}

TEST_F(SessionTest, DecisionsEqualTheOfflinePipeline) {
  Open();
  std::vector<Sample> offline;
  std::vector<float> p_online;
  for (const auto& m : testing::RobotStream(0.05, 4.0, 0.07)) {
    const v1::Sample& in = m.samples().samples(0);
    Sample s;
    s.stream = StreamId::kRobot;
    s.t = in.t();
    std::copy(in.values().begin(), in.values().end(), s.values.begin());
    offline.push_back(s);
    for (const auto& r : Send(m))
      if (r.has_decision()) p_online.push_back(r.decision().p_sed());
  }
  v1::ClientMessage end;
  end.mutable_end();
  for (const auto& r : Send(end))
    if (r.has_decision()) p_online.push_back(r.decision().p_sed());
  auto blocks = IntegrateAll(offline);
  ASSERT_TRUE(blocks.ok());
  testing::FakeScorer scorer(3);
  std::vector<float> p_offline;
  std::vector<float> window(3 * kNumBlockFeatures);
  for (size_t end_block = 2; end_block < blocks->size(); ++end_block) {
    float* out = window.data();
    for (size_t b = end_block - 2; b <= end_block; ++b) {
      out = std::copy((*blocks)[b].features.begin(), (*blocks)[b].features.end(), out);
    }
    p_offline.push_back(*scorer.Score(window.data()));
  }
  EXPECT_EQ(p_online, p_offline);
}

// protobuf's varint of v, 64 bits wide (frame_codec.h's AppendVarint32 takes 32).
void AppendVarint(uint64_t v, std::string* out) {
  for (; v >= 0x80; v >>= 7) out->push_back(static_cast<char>(v | 0x80));
  out->push_back(static_cast<char>(v));
}

// m (samples only) encoded by hand with each value as its own fixed32 field (tag 0x1d), which
// protobuf reads as it reads the packed form it writes itself.
std::string UnpackedEncoding(const v1::ClientMessage& m) {
  std::string samples;
  for (const v1::Sample& s : m.samples().samples()) {
    std::string one;
    one.push_back(0x08);
    AppendVarint(static_cast<uint64_t>(static_cast<int64_t>(s.stream())), &one);
    one.push_back(0x11);
    const double t = s.t();
    one.append(reinterpret_cast<const char*>(&t), 8);
    for (float v : s.values()) {
      one.push_back(0x1d);
      one.append(reinterpret_cast<const char*>(&v), 4);
    }
    one.push_back(0x20);
    AppendVarint(s.missing_mask(), &one);
    samples.push_back(0x0a);
    AppendVarint(one.size(), &samples);
    samples += one;
  }
  std::string bytes(1, static_cast<char>(0x12));
  AppendVarint(samples.size(), &bytes);
  return bytes + samples;
}

// OnFrame decodes a frame that is ClientMessage{samples} alone with DecodeSamplesFast into reused
// records, and any other shape (two samples fields, unpacked values) with the general parser: each,
// and a frame large enough not to be kept, must give the decisions OnMessage gives for the same
// messages.
TEST_F(SessionTest, FramesGiveTheDecisionsOfTheirMessages) {
  auto collect = [](const std::vector<v1::ServerMessage>& out, std::vector<float>* p) {
    for (const auto& r : out) {
      ASSERT_FALSE(r.has_error()) << r.error().message();
      if (r.has_decision()) p->push_back(r.decision().p_sed());
    }
  };
  auto on_frame = [this](const std::string& bytes) {
    std::vector<v1::ServerMessage> out;
    session_->OnFrame(reinterpret_cast<const uint8_t*>(bytes.data()), bytes.size(), now_us_, &out);
    return out;
  };
  // The first 500 samples in one message whose frame is over 16 KiB (its parsed objects are not
  // kept), then one sample per message.
  const auto stream = testing::RobotStream(0.005, 8.0, 0.01);
  std::vector<v1::ClientMessage> messages(1);
  for (size_t i = 0; i < stream.size(); ++i) {
    if (i < 500) {
      messages[0].mutable_samples()->MergeFrom(stream[i].samples());
    } else {
      messages.push_back(stream[i]);
    }
  }
  ASSERT_GT(messages[0].ByteSizeLong(), 16u * 1024);

  std::vector<float> by_message, by_frame, by_merged_frame;
  Open();
  for (const auto& m : messages) collect(Send(m), &by_message);
  ASSERT_GT(by_message.size(), 10u);

  Reset(Options());
  Open();
  for (const auto& m : messages) collect(on_frame(m.SerializeAsString()), &by_frame);
  EXPECT_EQ(by_frame, by_message);
  EXPECT_EQ(session_->samples_received(), stream.size());

  // Two samples fields in one payload (protobuf merges them): not the one-field shape.
  Reset(Options());
  Open();
  collect(on_frame(messages[0].SerializeAsString()), &by_merged_frame);
  for (size_t k = 1; k < messages.size(); k += 2) {
    std::string bytes = messages[k].SerializeAsString();
    if (k + 1 < messages.size()) bytes += messages[k + 1].SerializeAsString();
    collect(on_frame(bytes), &by_merged_frame);
  }
  EXPECT_EQ(by_merged_frame, by_message);
  EXPECT_EQ(session_->samples_received(), stream.size());
  EXPECT_EQ(session_->frames(), 1 + 1 + (messages.size() - 1 + 1) / 2);  // hello, big, pairs

  // The same messages with their values unpacked (one fixed32 field per value: legal, and left
  // by the session's fast decoder to protobuf): the same decisions through the other parse.
  std::vector<float> by_unpacked_frame;
  Reset(Options());
  Open();
  for (const auto& m : messages) collect(on_frame(UnpackedEncoding(m)), &by_unpacked_frame);
  EXPECT_EQ(by_unpacked_frame, by_message);
  EXPECT_EQ(session_->samples_received(), stream.size());
}

TEST_F(SessionTest, ServerTimeIsMeasuredFromTheFrame) {
  Open();
  Reset(Options());
  Open();
  v1::Samples s;
  AddSample(&s, v1::STREAM_ROBOT, 0.1);
  AddSample(&s, v1::STREAM_ROBOT, 2.0);  // closes blocks 0..3: decisions at 1.0 and 1.5
  std::vector<v1::ServerMessage> out;
  v1::ClientMessage m;
  *m.mutable_samples() = s;
  now_us_ = 5000;
  session_->OnMessage(m, /*received_us=*/4000, &out);
  ASSERT_EQ(out.size(), 2u);
  EXPECT_EQ(out[0].decision().server_us(), 1000u);
}

TEST_F(SessionTest, SamplesBeforeHelloAreRejectedNotFatal) {
  v1::Samples s;
  AddSample(&s, v1::STREAM_ROBOT, 0.1);
  const v1::Error& e = OnlyError(SendSamples(s));
  EXPECT_EQ(e.code(), v1::Error::BAD_MESSAGE);
  EXPECT_FALSE(e.fatal());
  EXPECT_NE(e.message().find("frame 1: samples before hello"), std::string::npos) << e.message();
  Open();  // the session goes on
}

TEST_F(SessionTest, SecondHelloIsIgnored) {
  Open();
  const v1::Error& e = OnlyError(Send(HelloMessage("other")));
  EXPECT_EQ(e.code(), v1::Error::BAD_MESSAGE);
  EXPECT_FALSE(e.fatal());
  EXPECT_NE(e.message().find("frame 2: a second hello"), std::string::npos) << e.message();
  EXPECT_EQ(session_->robot_id(), "pepper-1");
  EXPECT_FALSE(session_->closed());
}

TEST_F(SessionTest, WrongVersionIsFatal) {
  v1::ClientMessage m = HelloMessage();
  m.mutable_hello()->set_protocol_version(2);
  auto out = Send(m);
  ASSERT_EQ(out.size(), 2u);
  EXPECT_EQ(out[0].error().code(), v1::Error::VERSION_MISMATCH);
  EXPECT_TRUE(out[0].error().fatal());
  EXPECT_TRUE(out[1].has_goodbye());
  EXPECT_TRUE(session_->closed());
  EXPECT_TRUE(Send(HelloMessage()).empty());  // closed: nothing more
}

TEST_F(SessionTest, UnknownModelIsFatalAndKnownNamesAreAccepted) {
  v1::ClientMessage m = HelloMessage();
  m.mutable_hello()->set_model_name("lstm-9000");
  const v1::Error& e = OnlyError(Send(m));
  EXPECT_EQ(e.code(), v1::Error::UNKNOWN_MODEL);
  EXPECT_NE(e.message().find("lstm-9000"), std::string::npos);
  for (const char* name : {"fake", "fake-tau1-eta0.5"}) {
    Reset(Options());
    m.mutable_hello()->set_model_name(name);
    ASSERT_TRUE(Send(m)[0].has_welcome()) << name;
  }
}

// Found by tests/fuzz/session_fuzz.cc: the error quoted the whole model_name, so a Hello near the
// frame limit gave an error over it, which the connection cannot send. The quote is cut, on a UTF-8
// character boundary (the reply must parse).
TEST_F(SessionTest, UnknownModelErrorFitsInAFrame) {
  v1::ClientMessage m = HelloMessage();
  std::string name = "x" + std::string(kMaxFrameBytes - 200, '\xC3');
  for (size_t i = 2; i < name.size(); i += 2) name[i] = '\xA9';  // "x" then "é" repeated
  m.mutable_hello()->set_model_name(name);
  auto out = Send(m);
  ASSERT_EQ(out.size(), 2u);
  const v1::Error& e = out[0].error();
  EXPECT_EQ(e.code(), v1::Error::UNKNOWN_MODEL);
  EXPECT_LT(e.message().size(), 400u);
  EXPECT_NE(e.message().find("... (" + std::to_string(name.size()) + " bytes)"), std::string::npos);
  std::string frame;
  ASSERT_TRUE(AppendFrame(out[0], &frame));
  v1::ServerMessage back;
  EXPECT_TRUE(back.ParseFromString(frame.substr(frame.size() - out[0].ByteSizeLong())));
  EXPECT_EQ(back.error().message(), e.message());
}

TEST_F(SessionTest, AuthToken) {
  SessionOptions o = Options();
  o.auth_token = "s3cret";
  Reset(o);
  const v1::Error& e = OnlyError(Send(HelloMessage()));
  EXPECT_EQ(e.code(), v1::Error::UNAUTHENTICATED);
  EXPECT_EQ(e.message().find("s3cret"), std::string::npos);
  Reset(o);
  v1::ClientMessage m = HelloMessage();
  m.mutable_hello()->set_auth_token("s3cret");
  EXPECT_TRUE(Send(m)[0].has_welcome());
}

TEST_F(SessionTest, InvalidProtobufIsNotFatal) {
  const uint8_t junk[] = {0xff, 0xff, 0xff, 0x01, 0x02};
  std::vector<v1::ServerMessage> out;
  session_->OnFrame(junk, sizeof junk, now_us_, &out);
  const v1::Error& e = OnlyError(out);
  EXPECT_EQ(e.code(), v1::Error::BAD_FRAME);
  EXPECT_FALSE(e.fatal());
  EXPECT_NE(e.message().find("frame 1: 5 bytes"), std::string::npos) << e.message();
  Open();
}

TEST_F(SessionTest, EmptyMessageIsNotFatal) {
  Open();
  const v1::Error& e = OnlyError(Send(v1::ClientMessage()));
  EXPECT_EQ(e.code(), v1::Error::BAD_MESSAGE);
  EXPECT_FALSE(session_->closed());
}

TEST_F(SessionTest, HeartbeatIsAnnouncedAndAnsweredByNothing) {
  auto out = Send(HelloMessage());
  ASSERT_EQ(out.size(), 1u);
  EXPECT_TRUE(out[0].welcome().takes_heartbeat());
  v1::ClientMessage heartbeat;
  heartbeat.mutable_heartbeat();
  for (int i = 0; i < 3 * static_cast<int>(kMaxErrorsPerSession); ++i) {
    EXPECT_TRUE(Send(heartbeat).empty());
  }
  EXPECT_FALSE(session_->closed());
  EXPECT_EQ(session_->errors_sent(), 0u);
}

TEST_F(SessionTest, UnknownStreamNamesTheSample) {
  Open();
  v1::Samples s;
  AddSample(&s, v1::STREAM_ROBOT, 0.1);
  AddSample(&s, static_cast<v1::Stream>(9), 0.2, 0.f, 3);
  AddSample(&s, v1::STREAM_ROBOT, 0.3);
  const v1::Error& e = OnlyError(SendSamples(s));
  EXPECT_EQ(e.code(), v1::Error::BAD_SAMPLE);
  EXPECT_FALSE(e.fatal());
  EXPECT_NE(e.message().find("frame 2 sample 1: unknown stream 9"), std::string::npos)
      << e.message();
  EXPECT_EQ(session_->samples_received(), 3u);
  EXPECT_EQ(session_->samples_rejected(), 1u);
}

TEST_F(SessionTest, WrongWidthNamesStreamAndWidth) {
  Open();
  v1::Samples s;
  AddSample(&s, v1::STREAM_OPENFACE, 0.1, 0.f, 21);
  const v1::Error& e = OnlyError(SendSamples(s));
  EXPECT_EQ(e.code(), v1::Error::BAD_SAMPLE);
  EXPECT_NE(e.message().find("frame 2 sample 0 (stream openface, t=0.1): stream openface takes "
                             "22 values, got 21"),
            std::string::npos)
      << e.message();
  v1::Samples many;
  AddSample(&many, v1::STREAM_DIALOG, 0.1, 0.f, 1000);  // far beyond any stream's width
  EXPECT_EQ(OnlyError(SendSamples(many)).code(), v1::Error::BAD_SAMPLE);
}

TEST_F(SessionTest, NanAndInfNameTheField) {
  Open();
  for (float bad : {std::numeric_limits<float>::quiet_NaN(), std::numeric_limits<float>::infinity(),
                    -std::numeric_limits<float>::infinity()}) {
    v1::Samples s;
    AddSample(&s, v1::STREAM_ROBOT, 0.1);
    s.mutable_samples(0)->set_values(1, bad);
    const v1::Error& e = OnlyError(SendSamples(s));
    EXPECT_EQ(e.code(), v1::Error::BAD_SAMPLE);
    EXPECT_NE(e.message().find("value 1 (face_distance) is not finite"), std::string::npos)
        << e.message();
  }
  v1::Samples t;
  AddSample(&t, v1::STREAM_ROBOT, std::numeric_limits<double>::infinity());
  EXPECT_NE(OnlyError(SendSamples(t)).message().find("timestamp"), std::string::npos);
  EXPECT_FALSE(session_->closed());
}

TEST_F(SessionTest, MissingMaskBeyondWidth) {
  Open();
  v1::Samples s;
  AddSample(&s, v1::STREAM_DIALOG, 0.1);
  s.mutable_samples(0)->set_missing_mask(1u << 3);
  EXPECT_NE(OnlyError(SendSamples(s)).message().find("missing_mask"), std::string::npos);
}

TEST_F(SessionTest, TimeGoingBackwardsIsRejected) {
  Open();
  v1::Samples s;
  AddSample(&s, v1::STREAM_ROBOT, 2.0);
  AddSample(&s, v1::STREAM_ROBOT, 1.0);  // same stream, earlier
  const v1::Error& e = OnlyError(SendSamples(s));
  EXPECT_EQ(e.code(), v1::Error::BAD_SAMPLE);
  EXPECT_NE(e.message().find("frame 2 sample 1 (stream robot, t=1)"), std::string::npos)
      << e.message();
  EXPECT_FALSE(session_->closed());
  v1::Samples ok;
  AddSample(&ok, v1::STREAM_ROBOT, 2.1);
  for (const auto& r : SendSamples(ok)) EXPECT_FALSE(r.has_error());
}

TEST_F(SessionTest, RateLimitPerBlockIsCrossed) {
  SessionOptions o = Options();
  o.max_samples_per_second = 20;  // 10 per block
  Reset(o);
  Open();
  v1::Samples s;
  for (int i = 0; i < 13; ++i) AddSample(&s, v1::STREAM_OPENSMILE, 0.01 * i);
  auto out = SendSamples(s);
  int errors = 0;
  for (const auto& r : out) errors += r.has_error();
  EXPECT_EQ(errors, 1);  // one error per block, not per sample
  EXPECT_EQ(OnlyError(out).code(), v1::Error::RESOURCE_EXHAUSTED);
  EXPECT_EQ(session_->samples_rejected(), 3u);
  v1::Samples next;  // the next block is fine
  AddSample(&next, v1::STREAM_OPENSMILE, 0.6);
  for (const auto& r : SendSamples(next)) EXPECT_FALSE(r.has_error());
}

TEST_F(SessionTest, DefaultRateLimitIsCrossedAtItsValue) {
  Open();  // kMaxSamplesPerSecond: kMaxSamplesPerSecond / 2 samples fit in one 500 ms block
  const uint32_t per_block = kMaxSamplesPerSecond / 2;
  v1::Samples s;
  for (uint32_t i = 0; i < per_block; ++i) AddSample(&s, v1::STREAM_OPENSMILE, 0.4 * i / per_block);
  for (const auto& r : SendSamples(s)) EXPECT_FALSE(r.has_error());
  v1::Samples one_more;
  AddSample(&one_more, v1::STREAM_OPENSMILE, 0.45);
  EXPECT_EQ(OnlyError(SendSamples(one_more)).code(), v1::Error::RESOURCE_EXHAUSTED);
  EXPECT_EQ(session_->samples_rejected(), 1u);
  EXPECT_FALSE(session_->closed());
}

TEST_F(SessionTest, TooManyErrorsIsFatal) {
  SessionOptions o = Options();
  o.max_errors = 5;
  Reset(o);
  Open();
  v1::Samples s;
  for (int i = 0; i < 10; ++i) AddSample(&s, static_cast<v1::Stream>(7), 0.1, 0.f, 2);
  auto out = SendSamples(s);
  ASSERT_GE(out.size(), 2u);
  EXPECT_EQ(out.size(), 4u + 2u);  // four non-fatal errors, then the fatal one and goodbye
  EXPECT_TRUE(out[4].error().fatal());
  EXPECT_EQ(out[4].error().code(), v1::Error::RESOURCE_EXHAUSTED);
  EXPECT_TRUE(out[5].has_goodbye());
  EXPECT_TRUE(session_->closed());
}

TEST_F(SessionTest, GapLimitIsNotFatal) {
  Open();
  v1::Samples s;
  AddSample(&s, v1::STREAM_ROBOT, 0.1);
  AddSample(&s, v1::STREAM_ROBOT, 0.1 + kMaxGapSeconds + 1);
  EXPECT_EQ(OnlyError(SendSamples(s)).code(), v1::Error::BAD_SAMPLE);
  EXPECT_FALSE(session_->closed());
}

// Found by tests/fuzz/session_fuzz.cc: a finite t too large for a block index was undefined
// behaviour in the rate limiter (BlockIndexOf) before it reached the integrator.
TEST_F(SessionTest, TimestampLimitIsNotFatal) {
  Open();
  v1::Samples s;
  AddSample(&s, v1::STREAM_ROBOT, 1e300);
  AddSample(&s, v1::STREAM_ROBOT, -1e300);
  AddSample(&s, v1::STREAM_ROBOT, 0.1);
  auto out = SendSamples(s);
  ASSERT_EQ(out.size(), 2u);
  for (const auto& m : out) {
    EXPECT_EQ(m.error().code(), v1::Error::BAD_SAMPLE);
    EXPECT_NE(m.error().message().find("beyond +-1e12 s"), std::string::npos)
        << m.error().message();
  }
  EXPECT_EQ(session_->samples_rejected(), 2u);
  EXPECT_FALSE(session_->closed());
}

TEST_F(SessionTest, ShutdownAndFailEndWithGoodbye) {
  Open();
  std::vector<v1::ServerMessage> out;
  session_->Shutdown(&out);
  ASSERT_EQ(out.size(), 2u);
  EXPECT_EQ(out[0].error().code(), v1::Error::SHUTTING_DOWN);
  EXPECT_EQ(out[1].goodbye().reason(), "shutting down");
  out.clear();
  session_->Fail(v1::Error::BAD_FRAME, "x", &out);  // already closed: nothing
  EXPECT_TRUE(out.empty());
}

TEST_F(SessionTest, SessionKeepsItsModelAcrossReloads) {
  Open();
  model_ = FakeModel(2.0, 1.0);
  EXPECT_EQ(session_->model_id(), "fake-tau1-eta0.5");
  Session fresh([this] { return model_; }, Options());
  std::vector<v1::ServerMessage> out;
  fresh.OnMessage(HelloMessage(), 0, &out);
  EXPECT_EQ(out[0].welcome().model_id(), "fake-tau2-eta1");
}

// --- The robot-facing contract (issue 11): raw tool values, late streams. ---

// Every p(SED) a session gives for `messages` and then EndSession, with the Goodbye.
struct Replayed {
  std::vector<double> t;
  std::vector<float> p;
  std::vector<v1::Decision> decisions;
  std::vector<std::string> errors;
  v1::Goodbye goodbye;
};
Replayed Replay(std::shared_ptr<const ServedModel> model, SessionOptions options,
                const std::vector<v1::ClientMessage>& messages, v1::ClientMessage hello) {
  options.now_us = [] { return int64_t{0}; };
  Session session([model] { return model; }, options);
  Replayed r;
  std::vector<v1::ServerMessage> out;
  auto take = [&] {
    for (const auto& m : out) {
      if (m.has_decision()) {
        r.t.push_back(m.decision().t());
        r.p.push_back(m.decision().p_sed());
        r.decisions.push_back(m.decision());
      } else if (m.has_error()) {
        r.errors.push_back(m.error().message());
      } else if (m.has_goodbye()) {
        r.goodbye = m.goodbye();
      }
    }
    out.clear();
  };
  session.OnMessage(hello, 0, &out);
  take();
  for (const auto& m : messages) {
    session.OnMessage(m, 0, &out);
    take();
  }
  v1::ClientMessage end;
  end.mutable_end();
  session.OnMessage(end, 0, &out);
  take();
  return r;
}

// A robot stream every 0.1 s and an OpenFace stream every 1/30 s over [0, t1), each sample in its
// own message; OpenFace's samples arrive `openface_behind` seconds after the robot's of the same
// time.
std::vector<v1::ClientMessage> TwoStreams(double t1, double openface_behind, float au = 2.5f) {
  // The 17 AU values au * (1 + 0.01 (k % 7)), so that au / 5 scales each by 5.
  struct Timed {
    double arrival;
    int order;
    v1::ClientMessage m;
  };
  std::vector<Timed> all;
  int order = 0;
  for (int k = 0; k * 0.1 < t1; ++k) {
    Timed x{k * 0.1, order++, {}};
    AddSample(x.m.mutable_samples(), v1::STREAM_ROBOT, k * 0.1, static_cast<float>(std::sin(k)));
    all.push_back(std::move(x));
  }
  for (int k = 0; k / 30.0 < t1; ++k) {
    Timed x{k / 30.0 + openface_behind, order++, {}};
    v1::Sample* s = x.m.mutable_samples()->add_samples();
    s->set_stream(v1::STREAM_OPENFACE);
    s->set_t(k / 30.0);
    for (int i = 0; i < 5; ++i) s->add_values(0.1f * i);  // gaze and head pose, radians
    for (int i = 5; i < 22; ++i) s->add_values(au * (1 + 0.01f * (k % 7)));
    all.push_back(std::move(x));
  }
  std::stable_sort(all.begin(), all.end(), [](const Timed& a, const Timed& b) {
    return a.arrival != b.arrival ? a.arrival < b.arrival : a.order < b.order;
  });
  std::vector<v1::ClientMessage> out;
  for (auto& x : all) out.push_back(std::move(x.m));
  return out;
}

TEST_F(SessionTest, LatenessComesFromTheDaemonOrTheHelloWithinItsBound) {
  SessionOptions o;  // the daemon's default
  Reset(o);
  auto out = Send(HelloMessage());
  ASSERT_TRUE(out[0].has_welcome());
  EXPECT_DOUBLE_EQ(out[0].welcome().lateness_s(), kDefaultLatenessSeconds);
  EXPECT_DOUBLE_EQ(out[0].welcome().limits().max_lateness_s(), kMaxLatenessSeconds);

  Reset(o);
  v1::ClientMessage hello = HelloMessage();
  hello.mutable_hello()->set_lateness_s(0);  // zero is a request, not "unset"
  out = Send(hello);
  ASSERT_TRUE(out[0].has_welcome());
  EXPECT_DOUBLE_EQ(out[0].welcome().lateness_s(), 0.0);

  Reset(o);
  hello.mutable_hello()->set_lateness_s(kMaxLatenessSeconds + 0.5);
  out = Send(hello);
  const v1::Error e = OnlyError(out);
  EXPECT_TRUE(e.fatal());
  EXPECT_EQ(e.code(), v1::Error::BAD_MESSAGE);
  EXPECT_NE(e.message().find("hello.lateness_s"), std::string::npos) << e.message();
  EXPECT_TRUE(session_->closed());
}

TEST_F(SessionTest, AStreamBehindWithinTheLatenessGivesTheDecisionsOfTheMergedOrder) {
  SessionOptions o;
  o.lateness_seconds = 0.5;
  const Replayed in_order = Replay(model_, o, TwoStreams(6.0, 0.0), HelloMessage());
  const Replayed behind = Replay(model_, o, TwoStreams(6.0, 0.3), HelloMessage());
  // Lateness 0 on the in-order stream is the offline pipeline (blocks close at once).
  o.lateness_seconds = 0;
  const Replayed offline = Replay(model_, o, TwoStreams(6.0, 0.0), HelloMessage());
  ASSERT_EQ(offline.errors, std::vector<std::string>{});
  ASSERT_GT(offline.p.size(), 5u);
  EXPECT_EQ(in_order.p, offline.p);
  EXPECT_EQ(behind.errors, std::vector<std::string>{});
  EXPECT_EQ(behind.t, offline.t);
  EXPECT_EQ(behind.p, offline.p);  // bit for bit
  EXPECT_EQ(behind.goodbye.samples_rejected(), 0u);
  EXPECT_EQ(behind.goodbye.samples_late(), 0u);
  // Without the lateness the lagging stream is mostly dropped, and the decisions differ.
  const Replayed no_lateness = Replay(model_, o, TwoStreams(6.0, 0.3), HelloMessage());
  EXPECT_GT(no_lateness.goodbye.samples_late(), 50u);
  EXPECT_NE(no_lateness.p, offline.p);
}

TEST_F(SessionTest, LateSamplesAreCountedAndLoggedNeverErrorsAndNeverCloseTheSession) {
  SessionOptions o;
  o.lateness_seconds = 0.5;
  o.max_errors = 10;  // far fewer than the late samples: they must not count as errors
  std::vector<std::pair<uint64_t, std::string>> reports;
  o.on_late = [&](uint64_t n, const std::string& last) { reports.emplace_back(n, last); };
  const Replayed r = Replay(model_, o, TwoStreams(20.0, 0.8), HelloMessage());
  EXPECT_EQ(r.errors, std::vector<std::string>{});
  EXPECT_EQ(r.goodbye.reason(), "end of session");
  EXPECT_GT(r.goodbye.samples_late(), 100u);
  EXPECT_EQ(r.goodbye.samples_rejected(), r.goodbye.samples_late());
  // The clock stands still: one report when the first came, one at the Goodbye with the total.
  ASSERT_EQ(reports.size(), 2u);
  EXPECT_EQ(reports[0].first, 1u);
  EXPECT_EQ(reports[1].first, r.goodbye.samples_late());
  EXPECT_NE(reports[1].second.find("stream openface"), std::string::npos) << reports[1].second;
}

TEST_F(SessionTest, RawToolValuesGoThroughTheModelsTransforms) {
  // The model's mapping divides AU intensities by 5 (OpenFace writes 0-5): raw 2.5 must give what a
  // model with no transform gives for 0.5, and not what it gives for 2.5.
  auto untransformed = std::make_shared<ServedModel>(*model_);
  untransformed->info.input = InputMapping::Default().Untransformed();
  ASSERT_EQ(model_->info.input[feat::kAU01].transform, Transform::kDivide);
  SessionOptions o;
  o.lateness_seconds = 0;
  const Replayed raw = Replay(model_, o, TwoStreams(4.0, 0, /*au=*/2.5f), HelloMessage());
  const Replayed scaled = Replay(untransformed, o, TwoStreams(4.0, 0, /*au=*/0.5f), HelloMessage());
  const Replayed unscaled =
      Replay(untransformed, o, TwoStreams(4.0, 0, /*au=*/2.5f), HelloMessage());
  ASSERT_GT(raw.p.size(), 3u);
  ASSERT_EQ(raw.p.size(), scaled.p.size());
  for (size_t i = 0; i < raw.p.size(); ++i) EXPECT_NEAR(raw.p[i], scaled.p[i], 1e-6) << i;
  EXPECT_NE(raw.p, unscaled.p);
}

TEST_F(SessionTest, WelcomeNamesEachValuesSourceColumnAndUnit) {
  auto out = Send(HelloMessage());
  const v1::Welcome& w = out[0].welcome();
  ASSERT_EQ(w.schema_size(), 4);
  for (const v1::StreamSchema& s : w.schema()) {
    EXPECT_EQ(s.source_columns_size(), s.values_size());
    EXPECT_EQ(s.units_size(), s.values_size());
  }
  EXPECT_EQ(w.schema(1).source_columns(0), "gaze_angle_x");
  EXPECT_EQ(w.schema(1).source_columns(5), "AU01_r");
  EXPECT_EQ(w.schema(1).units(5), "OpenFace AU intensity 0-5");
  EXPECT_EQ(w.schema(2).source_columns(1), "F0_sma");
  EXPECT_EQ(w.schema(0).units(0), "m");
}

// Stream notices (proto/sed.proto StreamNotice): a frame every 0.1 s of robot time carrying one
// sample of each of `streams`, from t0 to t1 (exclusive); the notices that came, in order.
class StreamNoticeTest : public SessionTest {
 protected:
  static SessionOptions WithGrace(double grace) {
    SessionOptions o = Options();
    o.stream_grace_seconds = grace;
    return o;
  }
  std::vector<v1::StreamNotice> Stream(const std::vector<v1::Stream>& streams, int from_tenth,
                                       int to_tenth, int64_t wall_step_us = 100'000) {
    std::vector<v1::StreamNotice> notices;
    for (int k = from_tenth; k < to_tenth; ++k) {
      v1::Samples samples;
      for (v1::Stream stream : streams) testing::AddSample(&samples, stream, k / 10.0);
      now_us_ += wall_step_us;
      for (const auto& r : SendSamples(samples)) {
        EXPECT_FALSE(r.has_error()) << r.error().message();
        if (r.has_notice()) notices.push_back(r.notice());
      }
    }
    return notices;
  }
};

TEST_F(StreamNoticeTest, AStreamWithoutASampleForTheGraceIsAnnouncedOnceInRobotTime) {
  Reset(WithGrace(2.0));
  const auto w = Send(HelloMessage());
  ASSERT_EQ(w.size(), 1u);
  EXPECT_DOUBLE_EQ(w[0].welcome().stream_grace_s(), 2.0);
  EXPECT_EQ(w[0].welcome().reads_streams_size(), 4);
  // Robot samples only, from t = 1 (the session's first sample starts every stream's clock).
  const auto notices = Stream({v1::STREAM_ROBOT}, 10, 100);
  ASSERT_EQ(notices.size(), 3u);  // openface, opensmile, dialog; never robot; once each
  const v1::Stream expected[] = {v1::STREAM_OPENFACE, v1::STREAM_OPENSMILE, v1::STREAM_DIALOG};
  for (size_t i = 0; i < notices.size(); ++i) {
    const v1::StreamNotice& n = notices[i];
    EXPECT_EQ(n.kind(), v1::StreamNotice::ABSENT);
    EXPECT_EQ(n.stream(), expected[i]);
    EXPECT_DOUBLE_EQ(n.t(), 3.0);  // the first frame 2 s of robot time after t = 1
    EXPECT_DOUBLE_EQ(n.last_t(), 1.0);
    EXPECT_FALSE(n.ever());
    EXPECT_EQ(n.count(), 1u);
  }
  EXPECT_NE(notices[2].message().find("stream dialog: no sample for 2 s of robot time"),
            std::string::npos)
      << notices[2].message();
  // Decisions went on all along, and the session ends as usual.
  v1::ClientMessage end;
  end.mutable_end();
  const auto out = Send(end);
  ASSERT_FALSE(out.empty());
  EXPECT_TRUE(out.back().has_goodbye());
  EXPECT_EQ(out.back().goodbye().decisions_sent(), 18u - 3u + 1u);
}

TEST_F(StreamNoticeTest, TheWallClockDoesNotCountOnlyRobotTimeDoes) {
  Reset(WithGrace(2.0));
  Open();
  // An hour of wall clock between frames, 1.9 s of robot time: nothing is absent yet.
  EXPECT_TRUE(Stream({v1::STREAM_ROBOT}, 0, 20, /*wall_step_us=*/3'600'000'000).empty());
  // All four streams at full speed for 10 s of robot time with no wall time at all: none absent.
  Reset(WithGrace(2.0));
  Open();
  EXPECT_TRUE(
      Stream({v1::STREAM_ROBOT, v1::STREAM_OPENFACE, v1::STREAM_OPENSMILE, v1::STREAM_DIALOG}, 0,
             100, /*wall_step_us=*/0)
          .empty());
}

TEST_F(StreamNoticeTest, AStreamThatComesBackIsResumedAndAnnouncedAgainIfItGoes) {
  Reset(WithGrace(2.0));
  Open();
  const std::vector<v1::Stream> all = {v1::STREAM_ROBOT, v1::STREAM_OPENFACE, v1::STREAM_OPENSMILE,
                                       v1::STREAM_DIALOG};
  const std::vector<v1::Stream> no_camera = {v1::STREAM_ROBOT, v1::STREAM_OPENSMILE,
                                             v1::STREAM_DIALOG};
  EXPECT_TRUE(Stream(all, 0, 30).empty());
  auto notices = Stream(no_camera, 30, 80);  // the camera's last sample at 2.9: absent at 4.9
  ASSERT_EQ(notices.size(), 1u);
  EXPECT_EQ(notices[0].kind(), v1::StreamNotice::ABSENT);
  EXPECT_EQ(notices[0].stream(), v1::STREAM_OPENFACE);
  EXPECT_DOUBLE_EQ(notices[0].t(), 4.9);
  EXPECT_DOUBLE_EQ(notices[0].last_t(), 2.9);
  EXPECT_TRUE(notices[0].ever());
  EXPECT_EQ(session_->model_id(), "fake-tau1-eta0.5");
  notices = Stream(all, 80, 81);
  ASSERT_EQ(notices.size(), 1u);
  EXPECT_EQ(notices[0].kind(), v1::StreamNotice::RESUMED);
  EXPECT_EQ(notices[0].stream(), v1::STREAM_OPENFACE);
  EXPECT_DOUBLE_EQ(notices[0].t(), 8.0);
  EXPECT_EQ(notices[0].count(), 1u);
  notices = Stream(no_camera, 81, 120);
  ASSERT_EQ(notices.size(), 1u);
  EXPECT_EQ(notices[0].kind(), v1::StreamNotice::ABSENT);
  EXPECT_EQ(notices[0].count(), 2u);  // the second absence: the daemon logs only the first
}

TEST_F(StreamNoticeTest, NoNoticeForAStreamTheModelDoesNotRead) {
  // A mapping with no tool column for DIALOG: the model takes nothing from it.
  auto no_dialog = std::make_shared<ServedModel>(*model_);
  const StreamInfo& dialog = GetStreamInfo(StreamId::kDialog);
  for (int i = 0; i < dialog.width; ++i)
    no_dialog->info.input.at(dialog.first_feature + i).column.clear();
  EXPECT_EQ(StreamsRead(no_dialog->info), (std::array<bool, kNumStreams>{true, true, true, false}));
  EXPECT_EQ(StreamsRead(model_->info), (std::array<bool, kNumStreams>{true, true, true, true}));
  model_ = no_dialog;
  Reset(WithGrace(1.0));
  const auto w = Send(HelloMessage());
  ASSERT_EQ(w[0].welcome().reads_streams_size(), 3);
  EXPECT_EQ(w[0].welcome().reads_streams(2), v1::STREAM_OPENSMILE);
  EXPECT_TRUE(
      Stream({v1::STREAM_ROBOT, v1::STREAM_OPENFACE, v1::STREAM_OPENSMILE}, 0, 100).empty());
}

TEST_F(StreamNoticeTest, GraceZeroSendsNoneAndSparseDialogWaitsLonger) {
  Reset(WithGrace(0));
  const auto w = Send(HelloMessage());
  EXPECT_DOUBLE_EQ(w[0].welcome().stream_grace_s(), 0.0);
  EXPECT_TRUE(Stream({v1::STREAM_ROBOT}, 0, 200).empty());
  // Under utterance-duration no dialog sample comes between utterances: DIALOG gets 30 s.
  auto utterances = std::make_shared<ServedModel>(*model_);
  utterances->info.dialog = DialogFeatures::kUtteranceDuration;
  model_ = utterances;
  Reset(WithGrace(2.0));
  Open();
  const std::vector<v1::Stream> no_dialog = {v1::STREAM_ROBOT, v1::STREAM_OPENFACE,
                                             v1::STREAM_OPENSMILE};
  EXPECT_TRUE(Stream(no_dialog, 0, 290).empty());
  const auto notices = Stream(no_dialog, 290, 310);
  ASSERT_EQ(notices.size(), 1u);
  EXPECT_EQ(notices[0].stream(), v1::STREAM_DIALOG);
  EXPECT_DOUBLE_EQ(notices[0].t(), 30.0);
}

// Provenance: robot samples from t = 0, OpenFace (a camera that starts late) from t = 2 on. The
// session's earliest sample is at 0, a block's start, so no block is partial; OpenFace's coverage
// is the share of each window's blocks from block 4 on.
TEST_F(SessionTest, DecisionsSayWhatTheirWindowWasMadeFrom) {
  SessionOptions o;
  o.lateness_seconds = 0.5;
  std::vector<v1::ClientMessage> messages;
  for (const auto& m : TwoStreams(8.0, 0.0)) {
    const v1::Sample& s = m.samples().samples(0);
    if (s.stream() == v1::STREAM_OPENFACE && s.t() < 2.0) continue;  // the camera starts at 2 s
    messages.push_back(m);
  }
  const Replayed r = Replay(model_, o, messages, HelloMessage());
  ASSERT_EQ(r.errors, std::vector<std::string>{});
  ASSERT_FALSE(r.decisions.empty());
  const int blocks = model_->info.spec.blocks();
  for (const v1::Decision& d : r.decisions) {
    ASSERT_EQ(d.coverage_size(), kNumStreams);
    const int64_t last = BlockIndexOf(d.t()), first = last - (blocks - 1);
    int with_face = 0;
    for (int64_t b = first; b <= last; ++b) with_face += b >= 4 ? 1 : 0;  // 2 s = block 4
    EXPECT_FLOAT_EQ(d.coverage(0), 1.0f) << "robot, t=" << d.t();
    EXPECT_FLOAT_EQ(d.coverage(1), static_cast<float>(with_face) / blocks) << "t=" << d.t();
    EXPECT_FLOAT_EQ(d.coverage(2), 0.0f);
    EXPECT_FLOAT_EQ(d.coverage(3), 0.0f);
    EXPECT_FALSE(d.partial()) << "t=" << d.t();
    EXPECT_EQ(d.late_samples(), 0u);
  }
}

TEST_F(SessionTest, AWindowHoldingABlockBeforeTheSendersSamplesIsPartial) {
  SessionOptions o;
  o.lateness_seconds = 0;
  // Samples from t = 0.3: block 0 covers only [0.3, 0.5).
  std::vector<v1::ClientMessage> messages;
  for (int k = 3; k < 80; ++k) {
    v1::ClientMessage m;
    AddSample(m.mutable_samples(), v1::STREAM_ROBOT, k * 0.1, 1.0f);
    messages.push_back(m);
  }
  const Replayed r = Replay(model_, o, messages, HelloMessage());
  ASSERT_EQ(r.errors, std::vector<std::string>{});
  const int blocks = model_->info.spec.blocks();
  ASSERT_GT(r.decisions.size(), 2u);
  for (const v1::Decision& d : r.decisions) {
    const int64_t first = BlockIndexOf(d.t()) - (blocks - 1);
    EXPECT_EQ(d.partial(), first <= 0) << "t=" << d.t();
  }
  // A sender says from when it has everything: from 0 (nothing existed before 0.3), so nothing is
  // partial; from 1.2, the windows holding blocks 0-2 are.
  v1::ClientMessage hello = HelloMessage();
  hello.mutable_hello()->set_complete_from_t(0.0);
  for (const v1::Decision& d : Replay(model_, o, messages, hello).decisions) {
    EXPECT_FALSE(d.partial()) << "t=" << d.t();
  }
  hello.mutable_hello()->set_complete_from_t(1.2);
  for (const v1::Decision& d : Replay(model_, o, messages, hello).decisions) {
    const int64_t first = BlockIndexOf(d.t()) - (blocks - 1);
    EXPECT_EQ(d.partial(), first <= 2) << "t=" << d.t();
  }
  hello.mutable_hello()->set_complete_from_t(std::numeric_limits<double>::infinity());
  const Replayed bad = Replay(model_, o, messages, hello);
  ASSERT_FALSE(bad.errors.empty());
  EXPECT_NE(bad.errors[0].find("hello.complete_from_t"), std::string::npos) << bad.errors[0];
}

TEST_F(SessionTest, LateSamplesAreCountedInTheWindowsThatHoldTheirBlock) {
  SessionOptions o;
  o.lateness_seconds = 0.5;
  const Replayed r = Replay(model_, o, TwoStreams(20.0, 0.8), HelloMessage());
  ASSERT_EQ(r.errors, std::vector<std::string>{});
  uint64_t most = 0;
  for (const v1::Decision& d : r.decisions) most = std::max<uint64_t>(most, d.late_samples());
  // OpenFace 0.8 s behind with 0.5 s of lateness: some of its samples of each block are dropped,
  // and a window holds the count of its blocks'; at most all of the late ones.
  EXPECT_GT(most, 0u);
  EXPECT_LE(most, r.goodbye.samples_late());
  // Without lateness trouble, none: the same streams in time.
  for (const v1::Decision& d : Replay(model_, o, TwoStreams(20.0, 0.0), HelloMessage()).decisions) {
    EXPECT_EQ(d.late_samples(), 0u) << "t=" << d.t();
  }
}

}  // namespace
}  // namespace sed
