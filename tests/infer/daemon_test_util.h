#pragma once
// Test helpers for the daemon's tests: a fake model (no TorchScript) and message builders.

#include <boost/asio/ip/address.hpp>
#include <cmath>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "sedmon/features.h"
#include "sedmon/scorer.h"
#include "sedmon/sed.pb.h"

namespace sed::testing {

// p = sigmoid(mean of the window's present values), deterministic and cheap; counts its calls.
class FakeScorer : public Scorer {
 public:
  explicit FakeScorer(int blocks) : blocks_(blocks) {}
  const char* name() const override { return "fake"; }
  using Scorer::Score;
  StatusOr<float> Score(const float* window, int64_t /*first_block*/,
                        ScorerState* /*state*/) override {
    ++calls;
    double sum = 0;
    int n = 0;
    for (int i = 0; i < blocks_ * kNumBlockFeatures; ++i) {
      if (!std::isnan(window[i])) {
        sum += window[i];
        ++n;
      }
    }
    const double mean = n > 0 ? sum / n : 0.0;
    return static_cast<float>(1.0 / (1.0 + std::exp(-mean)));
  }
  int calls = 0;

 private:
  int blocks_;
};

// Served as "fake-tau<tau>-eta<eta>" (ModelInfo::Id).
inline std::shared_ptr<const ServedModel> FakeModel(double tau = 1.0, double eta = 0.5) {
  auto m = std::make_shared<ServedModel>();
  m->info.kind = "fake";
  m->info.spec = WindowSpec{tau, eta};
  m->info.window_blocks = m->info.spec.blocks();
  m->info.threshold = 0.6;
  m->scorer = std::make_shared<FakeScorer>(m->info.spec.blocks());
  return m;
}

inline v1::ClientMessage HelloMessage(const std::string& robot = "pepper-1") {
  v1::ClientMessage m;
  m.mutable_hello()->set_protocol_version(1);
  m.mutable_hello()->set_robot_id(robot);
  m.mutable_hello()->set_session_id("s1");
  return m;
}

inline void AddSample(v1::Samples* samples, v1::Stream stream, double t, float value = 0.25f,
                      int width = -1) {
  if (width < 0) {
    auto id = StreamFromNumber(static_cast<int>(stream));
    width = id.ok() ? GetStreamInfo(*id).width : 3;
  }
  v1::Sample* s = samples->add_samples();
  s->set_stream(stream);
  s->set_t(t);
  for (int i = 0; i < width; ++i) s->add_values(value);
}

// One robot sample every `step` seconds from t0 to t1 (exclusive), one message each.
inline std::vector<v1::ClientMessage> RobotStream(double t0, double t1, double step) {
  std::vector<v1::ClientMessage> out;
  for (double t = t0; t < t1 - 1e-9; t += step) {
    v1::ClientMessage m;
    AddSample(m.mutable_samples(), v1::STREAM_ROBOT, t, static_cast<float>(std::sin(t)));
    out.push_back(m);
  }
  return out;
}

// A PROXY protocol v2 header (haproxy's doc/proxy-protocol.txt) as a balancer sends it: command 1
// PROXY or 0 LOCAL, TCP over the addresses' family, then `tlvs` as given.
inline std::string ProxyV2Header(const std::string& source, uint16_t source_port,
                                 const std::string& destination, uint16_t destination_port,
                                 int command = 1, const std::string& tlvs = "") {
  const auto s = boost::asio::ip::make_address(source),
             d = boost::asio::ip::make_address(destination);
  std::string out("\x0D\x0A\x0D\x0A\x00\x0D\x0A\x51\x55\x49\x54\x0A", 12);
  out += static_cast<char>(0x20 | command);
  out += static_cast<char>(s.is_v4() ? 0x11 : 0x21);
  std::string block;
  auto put = [&block](const auto& bytes) { block.append(bytes.begin(), bytes.end()); };
  if (s.is_v4()) {
    put(s.to_v4().to_bytes());
    put(d.to_v4().to_bytes());
  } else {
    put(s.to_v6().to_bytes());
    put(d.to_v6().to_bytes());
  }
  for (uint16_t port : {source_port, destination_port}) {
    block += static_cast<char>(port >> 8);
    block += static_cast<char>(port & 0xFF);
  }
  block += tlvs;
  out += static_cast<char>(block.size() >> 8);
  out += static_cast<char>(block.size() & 0xFF);
  return out + block;
}

}  // namespace sed::testing
