#pragma once
// One robot's conversation with the daemon (proto/sed.proto), as a pure state machine: decoded
// client messages in, server messages out; no socket, no thread, no clock of its own (the caller
// passes the time a frame arrived and a clock for server_us), so every protocol path is tested
// without a network (tests/infer/session_test.cc).
//
//   Observe -> Welcome, and the connection becomes an observer
//   (infer/server/include/sedmon/observer_hub.h): it takes only EndSession after that. Hello ->
//   Welcome (the current model is fixed for the session's lifetime, so a reload never changes the
//   window or threshold a client was told about); Samples (raw tool values) -> ValidateSample ->
//   the model's InputMapping, per stream (StreamTransform: the transforms training applied) ->
//   BlockIntegrator::Add (with the session's lateness) -> WindowAssembler -> one Decision per
//   closed block once a window is full; Heartbeat -> nothing (its frame is activity for the idle
//   timeout); EndSession -> the open blocks are closed, their Decisions,
//   then Goodbye. A sample later than the lateness is dropped and counted, never an error.
//   A stream the model reads (StreamsRead) that has had no sample taken into a block for
//   stream_grace_seconds of robot time gets a StreamNotice ABSENT, once per absence, and RESUMED
//   when a sample of it is taken again (proto/sed.proto StreamNotice).
//
// Errors name the frame (1-based count of the client's messages), the sample index, the stream and
// the field. Only what makes going on impossible is fatal (a bad version, token or model name, a
// malformed frame, too many errors); then the session sends Error(fatal) and Goodbye and closed()
// becomes true. Everything else drops the offending message or sample and continues.
// Thread-safety: none; one Session per connection, driven by one strand.

#include <array>
#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "sedmon/block_integrator.h"
#include "sedmon/limits.h"
#include "sedmon/samples_decoder.h"
#include "sedmon/scorer.h"
#include "sedmon/sed.pb.h"
#include "sedmon/stream_transform.h"
#include "sedmon/window.h"

namespace sed {

struct SessionOptions {
  uint32_t max_frame_bytes = kMaxFrameBytes;          // reported in Welcome.limits
  uint32_t idle_timeout_ms = kDefaultIdleTimeoutMs;   // reported in Welcome.limits
  uint32_t max_queued_messages = kMaxQueuedMessages;  // reported in Welcome.limits
  uint32_t max_samples_per_second = kMaxSamplesPerSecond;
  uint32_t max_errors = kMaxErrorsPerSession;
  std::string auth_token;  // non-empty: Hello.auth_token must equal it
  // How long a block stays open for late streams when Hello.lateness_s is unset (--lateness-s);
  // Hello may ask for 0 .. max_lateness_seconds.
  double lateness_seconds = kDefaultLatenessSeconds;
  double max_lateness_seconds = kMaxLatenessSeconds;
  std::function<int64_t()> now_us;  // monotonic microseconds; default steady_clock
  // Called at most once per late_log_interval_ms (and at the session's end) when samples arrived
  // after their block closed: the session's late count so far and the last one's description.
  // Late samples get no error message (a lagging stream would flood the client and close the
  // session at max_errors); this is how the operator sees them.
  std::function<void(uint64_t samples_late, const std::string& last)> on_late;
  int late_log_interval_ms = kLateLogIntervalMs;
  // Robot time (the newest sample's t) a stream the model reads may go without a sample before a
  // StreamNotice ABSENT names it (--stream-grace-s); 0: no notices. Welcome.stream_grace_s.
  double stream_grace_seconds = kDefaultStreamGraceSeconds;
  // Whether Observe is taken (the connection then serves an ObserverHub subscription).
  bool observers = false;
};

// Returns the model new sessions get (the daemon's current one); never null.
using ModelSource = std::function<std::shared_ptr<const ServedModel>()>;

class Session {
 public:
  Session(ModelSource models, SessionOptions options);

  // A frame's payload as received (received_us: the clock when its last byte arrived). An
  // undecodable payload is a non-fatal BAD_FRAME (the framing itself is intact).
  void OnFrame(const uint8_t* payload, size_t size, int64_t received_us,
               std::vector<v1::ServerMessage>* out);
  void OnMessage(const v1::ClientMessage& message, int64_t received_us,
                 std::vector<v1::ServerMessage>* out);
  // The transport gave up (bad framing, idle client, slow reader): Error(fatal) and Goodbye.
  void Fail(v1::Error::Code code, const std::string& message, std::vector<v1::ServerMessage>* out);
  // The daemon is stopping: Error(SHUTTING_DOWN, fatal) and Goodbye. The decisions of blocks closed
  // so far are already in earlier output; open blocks are not closed (their data is incomplete).
  void Shutdown(std::vector<v1::ServerMessage>* out);

  bool closed() const { return closed_; }  // no more input is taken; close after writing *out
  bool welcomed() const { return model_ != nullptr; }  // a robot's session is open
  bool observer() const { return observer_; }          // Observe was accepted
  const std::string& observed_robot() const { return observed_robot_; }  // empty: all
  const std::string& observer_id() const { return observer_id_; }
  bool observes_ended() const { return observes_ended_; }  // Observe.ended_sessions
  const std::string& robot_id() const { return robot_id_; }
  const std::string& session_id() const { return session_id_; }
  std::string model_id() const;
  uint64_t frames() const { return frames_; }
  uint64_t samples_received() const { return samples_received_; }
  uint64_t samples_rejected() const { return samples_rejected_; }
  uint64_t samples_late() const { return samples_late_; }
  double lateness_seconds() const { return lateness_; }
  uint64_t decisions_sent() const { return decisions_sent_; }
  uint64_t errors_sent() const { return errors_sent_; }

 private:
  void OnHello(const v1::Hello& hello, std::vector<v1::ServerMessage>* out);
  void OnObserve(const v1::Observe& observe, std::vector<v1::ServerMessage>* out);
  // The version and token checks Hello and Observe share; false: closed with a fatal error.
  bool Admitted(const char* message, uint32_t protocol_version, const std::string& auth_token,
                const std::string& where, std::vector<v1::ServerMessage>* out);
  // What every Welcome says: the model's id, window, threshold and dialog features, the
  // protocol, the block length, the limits and the daemon's version (Hello adds the schema and
  // the session's lateness).
  void FillWelcome(const ServedModel& model, v1::Welcome* w) const;
  void OnSamples(const DecodedSamples& samples, int64_t received_us,
                 std::vector<v1::ServerMessage>* out);
  void OnEnd(int64_t received_us, std::vector<v1::ServerMessage>* out);
  void EmitDecisions(int64_t received_us, std::vector<v1::ServerMessage>* out);
  // Appends a non-fatal error (or a fatal one once max_errors is reached).
  void Error(v1::Error::Code code, const std::string& message, std::vector<v1::ServerMessage>* out);
  void Close(v1::Error::Code code, const std::string& message, const std::string& reason,
             std::vector<v1::ServerMessage>* out);
  void Goodbye(const std::string& reason, std::vector<v1::ServerMessage>* out);
  void CountLate(double t, const StreamInfo& info);
  void ReportLate();
  // The StreamNotices due at robot time newest_t_; sets next_notice_t_.
  void CheckStreams(std::vector<v1::ServerMessage>* out);

  ModelSource models_;
  SessionOptions options_;
  std::shared_ptr<const ServedModel> model_;  // set by Hello
  BlockIntegrator integrator_;                // rebuilt by Hello with the session's lateness
  double lateness_ = 0;
  // Per stream, the model's mapping (model_->info.input) laid out for whole samples.
  std::array<StreamTransform, kNumStreams> transforms_{};
  std::unique_ptr<WindowAssembler> assembler_;
  std::unique_ptr<ScorerState> scorer_state_;  // this session's, for model_->scorer
  DecodedSamples decoded_;                     // scratch, reused by OnFrame
  std::vector<Block> closed_blocks_;           // scratch, reused
  std::vector<float> window_;                  // scratch, reused
  // The sample being taken, reused: only its stream's width of values is written per sample (a
  // fresh Sample zeroed all kMaxStreamWidth of them first, a few percent of the pipeline).
  Sample sample_;
  bool closed_ = false;
  bool observer_ = false;
  std::string observed_robot_, observer_id_;
  bool observes_ended_ = false;
  std::string robot_id_, session_id_;
  uint64_t frames_ = 0, samples_received_ = 0, samples_rejected_ = 0, decisions_sent_ = 0,
           errors_sent_ = 0;
  uint64_t samples_late_ = 0, samples_late_reported_ = 0;
  int64_t late_reported_us_ = INT64_MIN;
  // The last late sample, described only when reported (not for each one counted in between).
  const char* last_late_stream_ = "";
  double last_late_t_ = 0, last_late_closed_before_ = 0;
  int64_t rate_block_ = INT64_MIN;  // block whose samples rate_count_ counts
  uint32_t rate_count_ = 0;
  // Stream presence (StreamNotice), in robot time, over samples taken into a block.
  struct StreamWatch {
    bool read = false;                         // the model reads it: watched
    double grace = 0;                          // its grace (0: not watched)
    bool seen = false;                         // a sample was taken this session
    double last_t = 0;                         // the newest sample taken (seen)
    bool absent = false;                       // an ABSENT was sent and no RESUMED since
    double absent_from = 0;                    // the notice's last_t
    uint32_t absences = 0;                     // ABSENT notices sent
    uint64_t taken = 0, taken_at_absence = 0;  // samples taken; of them, before the ABSENT
  };
  std::array<StreamWatch, kNumStreams> watch_{};
  bool any_sample_ = false;
  double first_t_ = 0, newest_t_ = 0;  // robot time of the first and the newest sample taken
  // The earliest robot time at which a stream not yet absent would be (a lower bound: samples
  // taken since move it later); CheckStreams recomputes it.
  double next_notice_t_ = 0;
};

// The streams `info`'s model reads, by StreamIndex: those with a feature whose input has a tool
// column. Every model fit and cv --export-folds write reads all four (they refuse a feature set
// without a stream, train/eval/include/sedmon/feature_set.h); a mapping that leaves a stream's
// columns empty says the model takes nothing from it, and no notice is sent about it.
std::array<bool, kNumStreams> StreamsRead(const ModelInfo& info);

// Welcome.schema: for every stream in protocol order, the value names, the source columns of
// `input` (the model's mapping) and the units the robot sends.
void FillSchema(const InputMapping& input, DialogFeatures dialog, v1::Welcome* welcome);

}  // namespace sed
