#include "bench_fleet.h"

#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <boost/asio.hpp>
#include <chrono>
#include <cmath>
#include <condition_variable>
#include <cstring>
#include <deque>
#include <functional>
#include <mutex>
#include <random>
#include <thread>

#include "sedmon/frame_codec.h"
#include "sedmon/sed.pb.h"

namespace sed::bench {
namespace {

namespace asio = boost::asio;
using asio::ip::tcp;
using Clock = std::chrono::steady_clock;

int64_t NowUs() {
  return std::chrono::duration_cast<std::chrono::microseconds>(Clock::now().time_since_epoch())
      .count();
}

// Robot time of every robot starts here (not at 0: proto3 would not encode a 0.0 timestamp, and
// the message templates patch encoded timestamps in place).
constexpr double kBaseT = 1000.0;
constexpr int kMessagesPerSecond = 10;  // one message per 100 ms of robot time, as sed_replay
constexpr int kVariants = 8;            // value sets cycled over messages (blocks get a variance)

// One message's samples: stream, samples of that stream per message, its rate (Hz). Sample q of
// message m is the stream's sample j = per_message * m + q at t = kBaseT + j / rate, an exact
// division, so block ends (multiples of 0.5) are hit exactly: the block [kBaseT + k/2, + 0.5)
// closes with the first sample of message 5 (k + 1), at kBaseT + (k + 1) / 2.
struct StreamRate {
  v1::Stream stream;
  int width;
  int per_message;
  int rate;
};
constexpr StreamRate kRates[] = {
    {v1::STREAM_ROBOT, 7, 1, 10},
    {v1::STREAM_OPENFACE, 22, 3, 30},
    {v1::STREAM_OPENSMILE, 16, 10, 100},
};

// The frames of the synthetic messages, encoded once per value variant; Append copies one and
// patches its timestamps (fixed64 doubles, so the frame's length never changes).
class MessageTemplates {
 public:
  MessageTemplates() {
    for (const StreamRate& r : kRates) {
      for (int q = 0; q < r.per_message; ++q) slots_.push_back({&r, q});
    }
    // Time order within a message (each stream must be in order; merged like sed_replay).
    std::stable_sort(slots_.begin(), slots_.end(), [](const Slot& a, const Slot& b) {
      return static_cast<double>(a.q) / a.rate->rate < static_cast<double>(b.q) / b.rate->rate;
    });
    for (int v = 0; v < kVariants; ++v) {
      std::mt19937 rng(17 + v);
      std::normal_distribution<float> normal(0.0f, 1.0f);
      v1::ClientMessage m;
      for (size_t i = 0; i < slots_.size(); ++i) {
        v1::Sample* s = m.mutable_samples()->add_samples();
        s->set_stream(slots_[i].rate->stream);
        s->set_t(Placeholder(i));
        for (int k = 0; k < slots_[i].rate->width; ++k) s->add_values(normal(rng));
      }
      std::string frame;
      AppendFrame(m, &frame);
      std::vector<size_t> offsets;
      for (size_t i = 0; i < slots_.size(); ++i) {
        const double p = Placeholder(i);
        const size_t at = frame.find(std::string(reinterpret_cast<const char*>(&p), sizeof p));
        offsets.push_back(at);  // checked by ok()
      }
      frames_.push_back(std::move(frame));
      offsets_.push_back(std::move(offsets));
    }
  }
  bool ok() const {
    for (const auto& o : offsets_) {
      for (size_t at : o) {
        if (at == std::string::npos) return false;
      }
    }
    return true;
  }
  size_t samples() const { return slots_.size(); }

  // Appends the frame of message m (robot time [kBaseT + m/10, kBaseT + (m+1)/10)), values of
  // variant `variant`.
  void Append(int64_t m, int variant, std::string* out) const {
    const std::string& f = frames_[variant % kVariants];
    const size_t at = out->size();
    out->append(f);
    for (size_t i = 0; i < slots_.size(); ++i) {
      const Slot& s = slots_[i];
      const int64_t j = s.rate->per_message * m + s.q;
      const double t = kBaseT + static_cast<double>(j) / s.rate->rate;
      std::memcpy(&(*out)[at + offsets_[variant % kVariants][i]], &t, sizeof t);
    }
  }

 private:
  struct Slot {
    const StreamRate* rate;
    int q;
  };
  static double Placeholder(size_t i) { return 1e7 + static_cast<double>(i) + 0.125; }
  std::vector<Slot> slots_;
  std::vector<std::string> frames_;
  std::vector<std::vector<size_t>> offsets_;
};

const MessageTemplates& Templates() {
  static const MessageTemplates* t = new MessageTemplates();
  return *t;
}

std::string EncodeClient(const v1::ClientMessage& m) {
  std::string frame;
  AppendFrame(m, &frame);
  return frame;
}

std::string HelloFrame(const std::string& robot) {
  v1::ClientMessage m;
  m.mutable_hello()->set_protocol_version(1);
  m.mutable_hello()->set_robot_id(robot);
  m.mutable_hello()->set_session_id(robot);
  // The simulated robots send their streams in time order, so they need no lateness: the latency
  // measured is the daemon's own. A robot at the default lateness (0.5 s) sees that much more.
  m.mutable_hello()->set_lateness_s(0);
  return EncodeClient(m);
}

std::string EndFrame() {
  v1::ClientMessage m;
  m.mutable_end();
  return EncodeClient(m);
}

double Percentile(std::vector<int32_t>* v, double q) {
  if (v->empty()) return 0;
  const size_t k = std::min(
      v->size() - 1,
      static_cast<size_t>(std::max(0.0, std::ceil(q * static_cast<double>(v->size())) - 1)));
  std::nth_element(v->begin(), v->begin() + static_cast<std::ptrdiff_t>(k), v->end());
  return (*v)[k];
}

// What both benches share: a connection with a strand, a write queue (one write in flight) and a
// frame reader; the bench decides what to do with each ServerMessage. A peer may dial again after
// losing its connection (OnLost, Redial): each connection has its own generation, and handlers of
// an earlier one find the generation changed and do nothing.
class Peer {
 public:
  Peer(asio::io_context& io, int index) : socket_(asio::make_strand(io)), index_(index) {}
  virtual ~Peer() = default;

  int index() const { return index_; }
  bool failed() const { return failed_; }
  bool done() const { return done_; }
  const std::string& failure() const { return failure_; }
  tcp::socket& socket() { return socket_; }

  // Connects, says hello and starts reading; `finished` is called once, on Goodbye or failure.
  void Start(const tcp::endpoint& ep, std::function<void(Peer*)> welcomed,
             std::function<void(Peer*)> finished) {
    ep_ = ep;
    welcomed_fn_ = std::move(welcomed);
    finished_fn_ = std::move(finished);
    Dial();
  }
  void Close() {
    asio::dispatch(socket_.get_executor(), [this] {
      boost::system::error_code ignored;
      socket_.close(ignored);
    });
  }

 protected:
  // On the strand, for every message received.
  virtual void OnMessage(const v1::ServerMessage& m, int64_t now_us) = 0;
  // On the strand, when the connection was lost (connect, read or write error, end of stream
  // before Goodbye): true when the peer will Redial, false to fail with `why`.
  virtual bool OnLost(const std::string& /*why*/) { return false; }
  // A new connection to the same endpoint, with hello (after OnLost returned true).
  void Redial() {
    if (!done_) Dial();
  }
  bool connected() const { return connected_; }

  // Frames given while not connected are dropped: they belong to a session that is gone.
  void Send(std::string frame) {
    if (!connected_) return;
    out_.push_back(std::move(frame));
    DoWrite();
  }
  bool writing() const { return writing_; }
  virtual void OnWritten() {}

  void Fail(const std::string& why) {
    if (done_) return;
    failed_ = true;
    failure_ = "connection " + std::to_string(index_) + ": " + why;
    Finish();
  }
  void Finish() {
    if (done_) return;
    done_ = true;
    boost::system::error_code ignored;
    socket_.close(ignored);
    if (finished_fn_) finished_fn_(this);
  }
  void Welcomed() {
    if (welcomed_fn_) welcomed_fn_(this);
  }

 private:
  void Dial() {
    const uint64_t gen = ++gen_;
    in_ = std::make_shared<FrameReader>();
    socket_.async_connect(ep_, [this, gen](const boost::system::error_code& ec) {
      if (gen != gen_ || done_) return;
      if (ec) return Lost("connect: " + ec.message());
      boost::system::error_code ignored;
      socket_.set_option(tcp::no_delay(true), ignored);  // as the daemon: small urgent frames
      connected_ = true;
      Send(HelloFrame("bench-" + std::to_string(index_)));
      DoRead();
    });
  }
  void Lost(const std::string& why) {
    if (done_) return;
    ++gen_;  // the old connection's handlers now do nothing
    connected_ = false;
    writing_ = false;
    out_.clear();
    boost::system::error_code ignored;
    socket_.close(ignored);
    if (!OnLost(why)) Fail(why);
  }
  void DoWrite() {
    if (writing_ || out_.empty() || done_) return;
    writing_ = true;
    // The frame in flight is owned by its handler: a lost connection clears out_ meanwhile.
    auto frame = std::make_shared<std::string>(std::move(out_.front()));
    out_.pop_front();
    asio::async_write(socket_, asio::buffer(*frame),
                      [this, frame, gen = gen_](const boost::system::error_code& ec, size_t) {
                        if (gen != gen_ || done_) return;
                        writing_ = false;
                        if (ec) return Lost("write: " + ec.message());
                        DoWrite();
                        OnWritten();
                      });
  }
  void DoRead() {
    if (done_) return;
    constexpr size_t kReadChunk = 4096;
    // The reader is the connection's: a read in flight keeps its buffer alive past a redial.
    std::shared_ptr<FrameReader> in = in_;
    socket_.async_read_some(asio::buffer(in->Prepare(kReadChunk), kReadChunk),
                            [this, in, gen = gen_](const boost::system::error_code& ec, size_t n) {
                              if (gen != gen_ || done_) return;
                              if (ec) return Lost("read: " + ec.message() + " (before goodbye)");
                              in->Commit(n);
                              const int64_t now = NowUs();
                              while (!done_ && gen == gen_) {
                                Frame frame;
                                std::string error;
                                const DecodeResult r = in->Next(&frame, &error);
                                if (r == DecodeResult::kNeedMore) break;
                                if (r == DecodeResult::kBad) return Fail("bad frame: " + error);
                                v1::ServerMessage m;
                                if (!m.ParseFromArray(frame.payload, static_cast<int>(frame.size)))
                                  return Fail("undecodable ServerMessage");
                                OnMessage(m, now);
                              }
                              if (done_ || gen != gen_) return;
                              in->Compact();
                              DoRead();
                            });
  }

  tcp::socket socket_;
  tcp::endpoint ep_;
  const int index_;
  uint64_t gen_ = 0;
  bool connected_ = false;
  std::deque<std::string> out_;
  bool writing_ = false;
  std::shared_ptr<FrameReader> in_;
  bool failed_ = false, done_ = false;
  std::string failure_;
  std::function<void(Peer*)> welcomed_fn_, finished_fn_;
};

// Counts peers that were welcomed and that finished, for the main thread to wait on.
class Latch {
 public:
  void Welcomed() { Bump(&welcomed_); }
  void Finished() { Bump(&finished_); }
  // Waits until pred(welcomed, finished) or the deadline; returns pred's last value.
  template <typename P>
  bool WaitUntil(Clock::time_point deadline, P pred) {
    std::unique_lock<std::mutex> lock(mu_);
    return cv_.wait_until(lock, deadline, [&] { return pred(welcomed_, finished_); });
  }

 private:
  void Bump(int* n) {
    {
      std::lock_guard<std::mutex> lock(mu_);
      ++*n;
    }
    cv_.notify_all();
  }
  std::mutex mu_;
  std::condition_variable cv_;
  int welcomed_ = 0, finished_ = 0;
};

// Runs an io_context on `threads` threads until Stop (then joins).
class IoThreads {
 public:
  explicit IoThreads(int threads) : guard_(asio::make_work_guard(io_)) {
    for (int i = 0; i < std::max(1, threads); ++i) threads_.emplace_back([this] { io_.run(); });
  }
  ~IoThreads() { Stop(); }
  void Stop() {
    guard_.reset();
    io_.stop();
    for (std::thread& t : threads_) {
      if (t.joinable()) t.join();
    }
  }
  asio::io_context& io() { return io_; }

 private:
  asio::io_context io_;
  asio::executor_work_guard<asio::io_context::executor_type> guard_;
  std::vector<std::thread> threads_;
};

// Connects peers with at most kConnectsInFlight handshakes pending, so that thousands of robots do
// not overflow the daemon's accept backlog (a dropped SYN is retried after a second).
constexpr int kConnectsInFlight = 64;

// Peer i connects to eps[i % eps.size()].
template <typename PeerT>
void ConnectAll(std::vector<std::unique_ptr<PeerT>>* peers, const std::vector<tcp::endpoint>& eps,
                Latch* latch, std::atomic<int>* next) {
  auto launch = std::make_shared<std::function<void()>>();
  *launch = [peers, eps, latch, next, launch_weak = std::weak_ptr<std::function<void()>>(launch)] {
    const int i = next->fetch_add(1);
    if (i >= static_cast<int>(peers->size())) return;
    auto again = launch_weak.lock();
    (*peers)[i]->Start(
        eps[static_cast<size_t>(i) % eps.size()],
        [latch, again](Peer*) {
          latch->Welcomed();
          if (again) (*again)();  // the next connection, once this one is in
        },
        [latch, again](Peer* p) {
          if (p->failed() && again) (*again)();  // keep the chain going past a failure
          latch->Finished();
        });
  };
  for (int k = 0; k < kConnectsInFlight; ++k) (*launch)();
  // From here `launch` lives in the callbacks of the peers it started (`again`), as long as they.
}

// ---------------------------------------------------------------------------------------------
// (b) fleet

class Robot : public Peer {
 public:
  Robot(asio::io_context& io, int index, int64_t messages, std::atomic<int64_t>* decisions,
        const ReconnectPolicy& reconnect)
      : Peer(io, index),
        timer_(socket().get_executor()),
        redial_timer_(socket().get_executor()),
        messages_(messages),
        sent_us_(static_cast<size_t>(messages), 0),
        decisions_total_(decisions),
        policy_(WithSeed(reconnect, index)),
        backoff_(policy_) {}

  // Streams message m at first_send + m * 100 ms (first_send: start + phase + 100 ms).
  void Stream(Clock::time_point first_send) {
    first_send_ = first_send;
    asio::dispatch(socket().get_executor(), [this] { Schedule(); });
  }

  // late_us: how long after its due time each message was sent. The bench's timers wake as late
  // as any thread on the machine: the same scheduling delay that a reply waits for a core.
  std::vector<int32_t> latency_us, server_us, late_us;
  int64_t decisions = 0, goodbye_decisions = 0, errors = 0;
  // Reconnects: how many, the messages dropped while away, and per reconnect that got a decision
  // again the time from the loss to it.
  int reconnects = 0;
  int64_t dropped_messages = 0;
  std::vector<double> gap_ms;

 protected:
  static ReconnectPolicy WithSeed(ReconnectPolicy p, int index) {
    if (p.seed == 0) p.seed = 0x5ed0000 + static_cast<uint64_t>(index);  // reproducible jitter
    return p;
  }
  bool OnLost(const std::string& /*why*/) override {
    if (!policy_.enabled() || next_ >= messages_) return false;  // nothing left to stream
    if (!away_) {
      away_ = true;
      lost_us_ = NowUs();
      ++reconnects;
    }
    const auto delay = backoff_.Next();
    if (!delay) return false;
    redial_timer_.expires_after(*delay);
    redial_timer_.async_wait([this](const boost::system::error_code& ec) {
      if (!ec) Redial();
    });
    return true;
  }
  void OnMessage(const v1::ServerMessage& m, int64_t now_us) override {
    if (m.has_welcome()) {
      if (away_) {  // a new session after a reconnect; the window fills again
        away_ = false;
        backoff_.Reset();
        awaiting_decision_ = true;
      } else {
        Welcomed();
      }
    } else if (m.has_decision()) {
      if (awaiting_decision_) {
        awaiting_decision_ = false;
        gap_ms.push_back(static_cast<double>(now_us - lost_us_) / 1000.0);
      }
      ++decisions;
      decisions_total_->fetch_add(1, std::memory_order_relaxed);
      // Block [t, t + 0.5) closed with the sample at t + 0.5, the first of message 10 (t + 0.5 -
      // kBaseT); a block closed by EndSession has no sending time.
      const int64_t closing = std::llround((m.decision().t() + 0.5 - kBaseT) * kMessagesPerSecond);
      if (closing >= 0 && closing < next_ && sent_us_[closing] > 0) {
        latency_us.push_back(static_cast<int32_t>(now_us - sent_us_[closing]));
        server_us.push_back(static_cast<int32_t>(m.decision().server_us()));
      }
    } else if (m.has_error()) {
      ++errors;
      if (m.error().fatal()) {
        Fail("fatal error " + v1::Error::Code_Name(m.error().code()) + ": " + m.error().message());
      }
    } else if (m.has_goodbye()) {
      goodbye_decisions = static_cast<int64_t>(m.goodbye().decisions_sent());
      Finish();
    }
  }

 private:
  void Schedule() {
    if (done()) return;
    timer_.expires_at(first_send_ + std::chrono::milliseconds(100) * next_);
    timer_.async_wait([this](const boost::system::error_code& ec) {
      if (ec || done()) return;
      std::string frame;
      Templates().Append(next_, static_cast<int>(next_ + index()), &frame);
      const Clock::time_point now = Clock::now();
      late_us.push_back(static_cast<int32_t>(
          std::chrono::duration_cast<std::chrono::microseconds>(now - timer_.expiry()).count()));
      if (!connected()) {
        ++dropped_messages;  // due while away: its session is gone
      } else if (!away_) {
        sent_us_[next_] = NowUs();  // the write starts now (Asio tries it at once)
      }
      ++next_;
      Send(std::move(frame));
      if (next_ < messages_) {
        Schedule();
      } else {
        Send(EndFrame());
      }
    });
  }

  asio::steady_timer timer_, redial_timer_;
  const int64_t messages_;
  int64_t next_ = 0;
  std::vector<int64_t> sent_us_;
  Clock::time_point first_send_;
  std::atomic<int64_t>* decisions_total_;
  ReconnectPolicy policy_;
  Backoff backoff_;
  bool away_ = false, awaiting_decision_ = false;
  int64_t lost_us_ = 0;
};

// ---------------------------------------------------------------------------------------------
// (c) saturation

constexpr int kFirehoseChunk = 50;  // messages per write (5 s of robot time, 10 blocks)

class Firehose : public Peer {
 public:
  Firehose(asio::io_context& io, int index, std::atomic<int64_t>* decisions,
           std::atomic<bool>* stop)
      : Peer(io, index), decisions_total_(decisions), stop_(stop) {}

  int64_t errors = 0;

 protected:
  void OnMessage(const v1::ServerMessage& m, int64_t) override {
    if (m.has_welcome()) {
      Welcomed();
      WriteChunk();
    } else if (m.has_decision()) {
      decisions_total_->fetch_add(1, std::memory_order_relaxed);
    } else if (m.has_error()) {
      ++errors;
      if (m.error().fatal()) {
        Fail("fatal error " + v1::Error::Code_Name(m.error().code()) + ": " + m.error().message());
      }
    } else if (m.has_goodbye()) {
      Finish();
    }
  }
  void OnWritten() override {
    if (!writing() && !ended_) WriteChunk();
  }

 private:
  void WriteChunk() {
    if (stop_->load()) {
      ended_ = true;
      Send(EndFrame());
      return;
    }
    std::string chunk;
    for (int i = 0; i < kFirehoseChunk; ++i, ++next_) {
      Templates().Append(next_, static_cast<int>(next_ + index()), &chunk);
    }
    Send(std::move(chunk));
  }

  std::atomic<int64_t>* decisions_total_;
  std::atomic<bool>* stop_;
  int64_t next_ = 0;
  bool ended_ = false;
};

double CpuPct(const ProcStats& a, const ProcStats& b, double seconds) {
  return seconds > 0 ? 100.0 * (b.cpu_s - a.cpu_s) / seconds : 0.0;
}

// Calls `sample` every `period` on its own thread until destroyed.
class Sampler {
 public:
  Sampler(std::chrono::duration<double> period, std::function<void()> sample)
      : thread_([this, period, sample = std::move(sample)] {
          std::unique_lock<std::mutex> lock(mu_);
          auto next = Clock::now();
          while (!stop_) {
            lock.unlock();
            sample();
            lock.lock();
            next += std::chrono::duration_cast<Clock::duration>(period);
            cv_.wait_until(lock, next, [this] { return stop_; });
          }
        }) {}
  ~Sampler() { Stop(); }
  // Returns once the last sample is taken; no sample after.
  void Stop() {
    {
      std::lock_guard<std::mutex> lock(mu_);
      stop_ = true;
    }
    cv_.notify_all();
    if (thread_.joinable()) thread_.join();
  }

 private:
  std::mutex mu_;
  std::condition_variable cv_;
  bool stop_ = false;
  std::thread thread_;  // last: starts once the members it uses exist
};

// Decisions a fleet of robots each sending `messages` messages must get: 5 messages per block (the
// last one closed by EndSession), one decision per closed block once a window is full.
int64_t ExpectedDecisions(int robots, int64_t messages, int window_blocks) {
  const int64_t blocks = (messages + 4) / 5;
  return static_cast<int64_t>(robots) * std::max<int64_t>(0, blocks - window_blocks + 1);
}

}  // namespace

int SamplesPerMessage() { return static_cast<int>(Templates().samples()); }

std::string SaturationStream(const std::string& robot, int64_t messages, int variant) {
  std::string out = HelloFrame(robot);
  for (int64_t m = 0; m < messages; ++m) Templates().Append(m, variant + static_cast<int>(m), &out);
  out += EndFrame();
  return out;
}

StatusOr<FleetResult> RunFleet(const FleetOptions& o) {
  if (!Templates().ok()) return Status::Internal("message templates: a timestamp was not found");
  const int64_t messages = std::llround(o.seconds * kMessagesPerSecond);
  // Every robot has a full window once its clock passed window_blocks * 0.5 s; the latest robot's
  // clock is 0.5 s behind the first's. The measured span ends while all robots still stream.
  const double steady_from = 0.5 + o.window_blocks * 0.5 + 0.2;
  const double steady_to = static_cast<double>(messages) / kMessagesPerSecond;
  if (steady_to - steady_from < 0.5) {
    return Status::InvalidArgument(
        "--seconds " + std::to_string(o.seconds) + " is too short for a window of " +
        std::to_string(o.window_blocks) + " blocks: the robots need " +
        std::to_string(steady_from + 0.5) + " s to reach a steady state worth measuring");
  }
  if (Status s = ValidateReconnectPolicy(o.reconnect); !s.ok()) return s;
  std::vector<tcp::endpoint> eps;
  std::vector<std::string> names;
  if (o.targets.empty()) {
    eps.emplace_back(asio::ip::make_address("127.0.0.1"), o.port);
    names.push_back("daemon");
  }
  for (const FleetTarget& t : o.targets) {
    boost::system::error_code ec;
    const auto address = asio::ip::make_address(t.host, ec);
    if (ec) return Status::InvalidArgument("fleet target '" + t.host + "': not an IP address");
    eps.emplace_back(address, t.port);
    names.push_back(t.name.empty() ? t.host + ":" + std::to_string(t.port) : t.name);
  }
  // Daemons that are not ours (o.daemon_pid < 0) are not measured.
  auto daemon_stats = [&]() -> StatusOr<ProcStats> {
    if (o.daemon_pid < 0) return ProcStats{};
    return ReadProcStats(o.daemon_pid);
  };
  SED_ASSIGN_OR_RETURN(ProcStats idle, daemon_stats());

  FleetResult r;
  r.robots = o.robots;
  r.rss_idle_mb = static_cast<double>(idle.rss_kib) / 1024.0;
  r.expected_decisions = ExpectedDecisions(o.robots, messages, o.window_blocks);

  std::atomic<int64_t> decisions{0};
  Latch latch;
  std::atomic<int> next{0};
  IoThreads io(o.threads);
  std::vector<std::unique_ptr<Robot>> robots;
  for (int i = 0; i < o.robots; ++i) {
    robots.push_back(std::make_unique<Robot>(io.io(), i, messages, &decisions, o.reconnect));
  }
  ConnectAll(&robots, eps, &latch, &next);
  const int n = o.robots;
  const bool all_in =
      latch.WaitUntil(Clock::now() + std::chrono::seconds(120),
                      [n](int welcomed, int finished) { return welcomed + finished >= n; });
  if (!all_in) return Status::Internal("robots not connected and welcomed within 120 s");

  // Robot i starts its clock 0.5 (1 - i / N) s after `start`: the robots' blocks close at
  // moments spread over 0.5 s and their messages over the 100 ms between sends. Message m goes
  // when the robot's clock reaches the end of its 100 ms, (m + 1) / 10 s.
  const Clock::time_point start = Clock::now() + std::chrono::milliseconds(200);
  for (auto& robot : robots) {
    const double delay = 0.5 * (1.0 - static_cast<double>(robot->index()) / o.robots);
    robot->Stream(
        start + std::chrono::milliseconds(100) +
        std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(delay)));
  }
  auto at = [&](double s) {
    return start + std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(s));
  };
  std::this_thread::sleep_until(at(steady_from));
  SED_ASSIGN_OR_RETURN(ProcStats d0, daemon_stats());
  SED_ASSIGN_OR_RETURN(ProcStats b0, ReadProcStats(::getpid()));
  const int64_t dec0 = decisions.load();
  const auto t0 = Clock::now();
  std::this_thread::sleep_until(at(steady_to));
  SED_ASSIGN_OR_RETURN(ProcStats d1, daemon_stats());
  SED_ASSIGN_OR_RETURN(ProcStats b1, ReadProcStats(::getpid()));
  const int64_t dec1 = decisions.load();
  r.measured_s = std::chrono::duration<double>(Clock::now() - t0).count();
  r.decisions_per_s = static_cast<double>(dec1 - dec0) / r.measured_s;
  r.daemon_cpu_pct = CpuPct(d0, d1, r.measured_s);
  r.bench_cpu_pct = CpuPct(b0, b1, r.measured_s);
  r.rss_mb = static_cast<double>(d1.rss_kib) / 1024.0;
  r.kib_per_session = static_cast<double>(d1.rss_kib - idle.rss_kib) / o.robots;

  // The last robot sends its EndSession at most 0.5 s + a message after steady_to.
  latch.WaitUntil(at(steady_to + 30.0), [n](int, int finished) { return finished >= n; });
  for (auto& robot : robots) robot->Close();
  io.Stop();
  std::vector<int32_t> latency, server, late;
  std::vector<std::vector<int32_t>> latency_by_target(eps.size());
  std::vector<double> gaps;
  r.expected_per_robot = ExpectedDecisions(1, messages, o.window_blocks);
  r.by_target.resize(eps.size());
  for (auto& robot : robots) {
    const size_t target = static_cast<size_t>(robot->index()) % eps.size();
    ++r.by_target[target].robots;
    auto& by = latency_by_target[target];
    by.insert(by.end(), robot->latency_us.begin(), robot->latency_us.end());
    if (robot->reconnects > 0) {
      ++r.reconnected_robots;
      r.reconnects += robot->reconnects;
      gaps.insert(gaps.end(), robot->gap_ms.begin(), robot->gap_ms.end());
    } else {
      ++r.survivor_robots;
      r.survivor_decisions_missing += std::max<int64_t>(0, r.expected_per_robot - robot->decisions);
    }
    r.dropped_messages += robot->dropped_messages;
    r.decisions += robot->decisions;
    r.goodbye_decisions += robot->goodbye_decisions;
    r.errors += robot->errors;
    if (robot->failed() || !robot->done()) {
      ++r.failed_robots;
      if (r.first_failure.empty()) {
        r.first_failure = robot->failed() ? robot->failure()
                                          : "robot " + std::to_string(robot->index()) +
                                                ": no goodbye within 30 s of the end";
      }
    }
    latency.insert(latency.end(), robot->latency_us.begin(), robot->latency_us.end());
    server.insert(server.end(), robot->server_us.begin(), robot->server_us.end());
    late.insert(late.end(), robot->late_us.begin(), robot->late_us.end());
  }
  r.latency_count = static_cast<int64_t>(latency.size());
  r.p50_us = Percentile(&latency, 0.5);
  r.p99_us = Percentile(&latency, 0.99);
  r.p999_us = Percentile(&latency, 0.999);
  r.max_us = Percentile(&latency, 1.0);
  r.server_p50_us = Percentile(&server, 0.5);
  r.server_p99_us = Percentile(&server, 0.99);
  r.send_late_p50_us = Percentile(&late, 0.5);
  r.send_late_p99_us = Percentile(&late, 0.99);
  for (size_t t = 0; t < eps.size(); ++t) {
    FleetTargetResult& b = r.by_target[t];
    b.name = names[t];
    b.latency_count = static_cast<int64_t>(latency_by_target[t].size());
    b.p50_us = Percentile(&latency_by_target[t], 0.5);
    b.p99_us = Percentile(&latency_by_target[t], 0.99);
  }
  r.gap_count = static_cast<int64_t>(gaps.size());
  if (!gaps.empty()) {
    std::sort(gaps.begin(), gaps.end());
    auto at = [&gaps](double q) {  // nearest rank, as Percentile
      const double k = std::max(0.0, std::ceil(q * static_cast<double>(gaps.size())) - 1);
      return gaps[std::min(gaps.size() - 1, static_cast<size_t>(k))];
    };
    r.gap_p50_ms = at(0.5);
    r.gap_p99_ms = at(0.99);
    r.gap_max_ms = gaps.back();
  }
  return r;
}

StatusOr<SoakResult> RunSoak(const SoakOptions& o) {
  if (!Templates().ok()) return Status::Internal("message templates: a timestamp was not found");
  if (o.robots < 1 || !(o.seconds > 0) || !(o.round_seconds > 0) || !(o.sample_seconds > 0)) {
    return Status::InvalidArgument("soak: robots, seconds, round and sample seconds must be > 0");
  }
  SoakResult r;
  r.robots = o.robots;
  const auto start = Clock::now();
  auto since_start = [start] {
    return std::chrono::duration<double>(Clock::now() - start).count();
  };
  auto sample_now = [&]() -> StatusOr<SoakSample> {
    SED_ASSIGN_OR_RETURN(ProcStats p, ReadProcStats(o.daemon_pid));
    return SoakSample{since_start(), p.rss_kib, p.fds, p.cpu_s};
  };
  std::mutex samples_mu;
  std::string sample_error;
  Sampler sampler(std::chrono::duration<double>(o.sample_seconds), [&] {
    auto s = sample_now();
    std::lock_guard<std::mutex> lock(samples_mu);
    if (!s.ok()) {
      if (sample_error.empty()) sample_error = s.status().ToString();
      return;
    }
    r.samples.push_back(*s);
    if (o.on_sample) o.on_sample(*s);
  });

  const int64_t total_messages = std::llround(o.seconds * kMessagesPerSecond);
  const int64_t round_messages =
      std::max<int64_t>(1, std::llround(o.round_seconds * kMessagesPerSecond));
  const tcp::endpoint ep(asio::ip::make_address("127.0.0.1"), o.port);
  for (int64_t sent = 0; sent < total_messages; sent += round_messages) {
    const int64_t messages = std::min(round_messages, total_messages - sent);
    r.expected_decisions += ExpectedDecisions(o.robots, messages, o.window_blocks);
    ++r.rounds;
    r.sessions += o.robots;
    std::atomic<int64_t> decisions{0};
    Latch latch;
    std::atomic<int> next{0};
    IoThreads io(o.threads);
    std::vector<std::unique_ptr<Robot>> robots;
    for (int i = 0; i < o.robots; ++i) {
      robots.push_back(
          std::make_unique<Robot>(io.io(), i, messages, &decisions, ReconnectPolicy{}));
    }
    ConnectAll(&robots, {ep}, &latch, &next);
    const int n = o.robots;
    if (!latch.WaitUntil(Clock::now() + std::chrono::seconds(120),
                         [n](int welcomed, int finished) { return welcomed + finished >= n; })) {
      return Status::Internal("round " + std::to_string(r.rounds) +
                              ": robots not connected and welcomed within 120 s");
    }
    const Clock::time_point go = Clock::now() + std::chrono::milliseconds(200);
    for (auto& robot : robots) {
      const double delay = 0.5 * (1.0 - static_cast<double>(robot->index()) / o.robots);
      robot->Stream(
          go + std::chrono::milliseconds(100) +
          std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(delay)));
    }
    const double round_s = static_cast<double>(messages) / kMessagesPerSecond;
    latch.WaitUntil(go + std::chrono::duration_cast<Clock::duration>(
                             std::chrono::duration<double>(round_s + 30.0)),
                    [n](int, int finished) { return finished >= n; });
    for (auto& robot : robots) robot->Close();
    io.Stop();
    for (auto& robot : robots) {
      r.decisions += robot->decisions;
      r.goodbye_decisions += robot->goodbye_decisions;
      r.errors += robot->errors;
      const std::string id = "bench-" + std::to_string(robot->index());
      r.decisions_by_robot[id] += robot->decisions;
      r.goodbye_decisions_by_robot[id] += robot->goodbye_decisions;
      if (robot->failed() || !robot->done()) {
        ++r.failed_sessions;
        if (r.first_failure.empty()) {
          r.first_failure = "round " + std::to_string(r.rounds) + ": " +
                            (robot->failed() ? robot->failure()
                                             : "robot " + std::to_string(robot->index()) +
                                                   ": no goodbye within 30 s of the end");
        }
      }
    }
    robots.clear();
    // Every session closed: the daemon's own closing of the sockets follows the Goodbyes it wrote.
    std::this_thread::sleep_for(std::chrono::milliseconds(500));
    SED_ASSIGN_OR_RETURN(SoakSample idle, sample_now());
    r.idle_samples.push_back(idle);
  }
  sampler.Stop();
  r.seconds = since_start();
  if (!sample_error.empty()) return Status::IoError("sampling the daemon: " + sample_error);
  return r;
}

StatusOr<SaturationResult> RunSaturation(const SaturationOptions& o) {
  if (!Templates().ok()) return Status::Internal("message templates: a timestamp was not found");
  SaturationResult r;
  r.connections = o.connections;
  std::atomic<int64_t> decisions{0};
  std::atomic<bool> stop{false};
  Latch latch;
  std::atomic<int> next{0};
  IoThreads io(o.threads);
  std::vector<std::unique_ptr<Firehose>> peers;
  for (int i = 0; i < o.connections; ++i) {
    peers.push_back(std::make_unique<Firehose>(io.io(), i, &decisions, &stop));
  }
  const tcp::endpoint ep(asio::ip::make_address("127.0.0.1"), o.port);
  ConnectAll(&peers, {ep}, &latch, &next);
  const int n = o.connections;
  if (!latch.WaitUntil(Clock::now() + std::chrono::seconds(60),
                       [n](int welcomed, int finished) { return welcomed + finished >= n; })) {
    return Status::Internal("connections not welcomed within 60 s");
  }
  std::this_thread::sleep_for(std::chrono::seconds(1));  // ramp-up: windows fill, buffers fill
  SED_ASSIGN_OR_RETURN(ProcStats d0, ReadProcStats(o.daemon_pid));
  SED_ASSIGN_OR_RETURN(ProcStats b0, ReadProcStats(::getpid()));
  const int64_t dec0 = decisions.load();
  const auto t0 = Clock::now();
  std::this_thread::sleep_for(std::chrono::duration<double>(o.seconds));
  SED_ASSIGN_OR_RETURN(ProcStats d1, ReadProcStats(o.daemon_pid));
  SED_ASSIGN_OR_RETURN(ProcStats b1, ReadProcStats(::getpid()));
  const int64_t dec1 = decisions.load();
  r.measured_s = std::chrono::duration<double>(Clock::now() - t0).count();
  stop = true;
  latch.WaitUntil(Clock::now() + std::chrono::seconds(30),
                  [n](int, int finished) { return finished >= n; });
  for (auto& p : peers) p->Close();
  io.Stop();
  r.decisions = dec1 - dec0;
  r.decisions_per_s = static_cast<double>(r.decisions) / r.measured_s;
  r.daemon_cpu_pct = CpuPct(d0, d1, r.measured_s);
  r.bench_cpu_pct = CpuPct(b0, b1, r.measured_s);
  for (auto& p : peers) {
    r.errors += p->errors;
    if (p->failed() || !p->done()) {
      ++r.failed_connections;
      if (r.first_failure.empty()) {
        r.first_failure = p->failed() ? p->failure()
                                      : "connection " + std::to_string(p->index()) + ": no goodbye";
      }
    }
  }
  return r;
}

}  // namespace sed::bench
