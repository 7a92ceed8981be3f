#include "sedmon/session.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>

#include "sedmon/features.h"
#include "sedmon/frame_codec.h"
#include "sedmon/samples_decoder.h"
#include "sedmon/token_file.h"
#include "sedmon/version.h"

namespace sed {
namespace {

// Frames up to this size leave their decoded arrays in decoded_ for the next frame to reuse.
constexpr size_t kKeepParsedFrameBytes = 16 * 1024;

// True when payload is exactly one ClientMessage.samples field (field 2, length-delimited: tag
// 0x12) spanning the whole payload; *inner is where the Samples bytes start. What follows the tag
// is a varint32 length and that many bytes: the wire framing's own shape, so DecodeFrame reads it.
bool IsSamplesOnly(const uint8_t* payload, size_t size, size_t* inner) {
  constexpr uint8_t kSamplesTag = (v1::ClientMessage::kSamplesFieldNumber << 3) | 2;
  if (size < 2 || payload[0] != kSamplesTag) return false;
  Frame field;
  std::string unused;
  if (DecodeFrame(payload + 1, payload + size, &field, &unused, static_cast<uint32_t>(size)) !=
      DecodeResult::kGood) {
    return false;
  }
  *inner = static_cast<size_t>(field.payload - payload);
  return 1 + field.consumed == size;
}

int64_t SteadyNowUs() {
  return std::chrono::duration_cast<std::chrono::microseconds>(
             std::chrono::steady_clock::now().time_since_epoch())
      .count();
}

std::string Num(double x) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.6g", x);
  return buf;
}

// A client's string quoted in a reply: at most kMaxQuotedBytes of it, cut on a UTF-8 character
// boundary (a proto3 string must stay valid UTF-8), so that the reply fits in one frame whatever
// the client sent (a 1 MiB model_name made the fatal UNKNOWN_MODEL error too large to send; found
// by tests/fuzz/session_fuzz.cc).
constexpr size_t kMaxQuotedBytes = 64;
std::string Quoted(const std::string& s) {
  if (s.size() <= kMaxQuotedBytes) return s;
  size_t n = kMaxQuotedBytes;
  while (n > 0 && (static_cast<unsigned char>(s[n]) & 0xC0) == 0x80) --n;
  return s.substr(0, n) + "... (" + std::to_string(s.size()) + " bytes)";
}

}  // namespace

void FillSchema(const InputMapping& input, DialogFeatures dialog, v1::Welcome* welcome) {
  for (StreamId id : kAllStreams) {
    const StreamInfo& info = GetStreamInfo(id);
    v1::StreamSchema* s = welcome->add_schema();
    s->set_stream(static_cast<v1::Stream>(static_cast<int>(id)));
    for (int i = 0; i < info.width; ++i) {
      const int f = info.first_feature + i;
      s->add_values(RawFeatureNames()[f]);
      s->add_source_columns(input[f].column);
      // A column other than the table's (another openSMILE config) is in that tool's own unit.
      if (id == StreamId::kDialog) {
        s->add_units(DialogUnit(dialog, i));
      } else {
        s->add_units(input[f].column == RawFeatureTable()[f].column ? RawFeatureTable()[f].unit
                                                                    : "as the tool writes it");
      }
    }
  }
}

std::array<bool, kNumStreams> StreamsRead(const ModelInfo& info) {
  std::array<bool, kNumStreams> read{};
  for (StreamId id : kAllStreams) {
    const StreamInfo& s = GetStreamInfo(id);
    for (int i = 0; i < s.width; ++i) {
      if (!info.input[s.first_feature + i].column.empty()) read[StreamIndex(id)] = true;
    }
  }
  return read;
}

Session::Session(ModelSource models, SessionOptions options)
    : models_(std::move(models)), options_(std::move(options)) {
  if (!options_.now_us) options_.now_us = SteadyNowUs;
}

std::string Session::model_id() const { return model_ ? model_->info.Id() : std::string(); }

void Session::OnFrame(const uint8_t* payload, size_t size, int64_t received_us,
                      std::vector<v1::ServerMessage>* out) {
  if (closed_) return;
  // The frame of almost every message: ClientMessage{samples} alone, i.e. its tag, a length and the
  // Samples bytes. Those are decoded by DecodeSamplesFast straight into decoded_, which is kept, so
  // such a frame costs no allocation and no protobuf object (protobuf's parse and its objects were
  // a seventh of the daemon's CPU at saturation, docs/performance.md). Bytes it does not take are
  // parsed by protobuf below, the reference it is tested against.
  if (size_t inner = 0; IsSamplesOnly(payload, size, &inner)) {
    if (DecodeSamplesFast(payload + inner, size - inner, &decoded_)) {
      ++frames_;
      OnSamples(decoded_, received_us, out);
      if (size > kKeepParsedFrameBytes) decoded_ = DecodedSamples();  // a large frame's arrays go
      return;
    }
  }
  v1::ClientMessage message;
  if (!message.ParseFromArray(payload, static_cast<int>(size))) {
    ++frames_;
    Error(v1::Error::BAD_FRAME,
          "frame " + std::to_string(frames_) + ": " + std::to_string(size) +
              " bytes that are not a valid sed.v1.ClientMessage (ignored)",
          out);
    return;
  }
  OnMessage(message, received_us, out);
}

void Session::OnMessage(const v1::ClientMessage& message, int64_t received_us,
                        std::vector<v1::ServerMessage>* out) {
  if (closed_) return;
  ++frames_;
  switch (message.kind_case()) {
    case v1::ClientMessage::kHello:
      OnHello(message.hello(), out);
      return;
    case v1::ClientMessage::kSamples:
      CopySamples(message.samples(), &decoded_);  // points into message, which outlives it
      OnSamples(decoded_, received_us, out);
      return;
    case v1::ClientMessage::kEnd:
      OnEnd(received_us, out);
      return;
    case v1::ClientMessage::kObserve:
      OnObserve(message.observe(), out);
      return;
    case v1::ClientMessage::kHeartbeat:
      // Its arrival is the activity the idle timeout counts (Connection: any read); nothing else.
      return;
    case v1::ClientMessage::KIND_NOT_SET:
      break;
  }
  Error(v1::Error::BAD_MESSAGE,
        "frame " + std::to_string(frames_) +
            ": a ClientMessage with none of hello, samples, end, observe set (ignored)",
        out);
}

bool Session::Admitted(const char* message, uint32_t protocol_version,
                       const std::string& auth_token, const std::string& where,
                       std::vector<v1::ServerMessage>* out) {
  if (protocol_version != 1) {
    Close(v1::Error::VERSION_MISMATCH,
          where + message + ".protocol_version is " + std::to_string(protocol_version) +
              ", this daemon speaks version 1",
          "version mismatch", out);
    return false;
  }
  if (!options_.auth_token.empty() && !SameToken(auth_token, options_.auth_token)) {
    Close(v1::Error::UNAUTHENTICATED, where + message + ".auth_token is missing or wrong",
          "unauthenticated", out);
    return false;
  }
  return true;
}

void Session::FillWelcome(const ServedModel& model, v1::Welcome* w) const {
  w->set_model_id(model.info.Id());
  w->set_tau(model.info.spec.tau);
  w->set_eta(model.info.spec.eta);
  w->set_threshold(model.info.threshold);
  w->set_tie_rule(TieRuleName(model.info.tie_rule));
  w->set_dialog_features(DialogFeaturesName(model.info.dialog));
  w->set_protocol_version(1);
  w->set_block_seconds(kBlockSeconds);
  v1::Limits* l = w->mutable_limits();
  l->set_max_frame_bytes(options_.max_frame_bytes);
  l->set_idle_timeout_ms(options_.idle_timeout_ms);
  l->set_max_queued_messages(options_.max_queued_messages);
  l->set_max_samples_per_second(options_.max_samples_per_second);
  l->set_max_lateness_s(options_.max_lateness_seconds);
  w->set_daemon_version(Version());
  w->set_takes_heartbeat(true);
}

void Session::OnObserve(const v1::Observe& observe, std::vector<v1::ServerMessage>* out) {
  const std::string where = "frame " + std::to_string(frames_) + ": ";
  if (model_ || observer_) {
    Close(v1::Error::BAD_MESSAGE,
          where + "observe after " + (observer_ ? "observe" : "hello") +
              " (a connection is either a robot's session or an observer, once)",
          "bad observe", out);
    return;
  }
  if (!Admitted("observe", observe.protocol_version(), observe.auth_token(), where, out)) return;
  if (!options_.observers) {
    Close(v1::Error::BAD_MESSAGE, where + "this daemon takes no observers", "no observers", out);
    return;
  }
  observer_ = true;
  observed_robot_ = observe.robot_id();
  observer_id_ = observe.observer_id();
  observes_ended_ = observe.ended_sessions();
  const std::shared_ptr<const ServedModel> model = models_();
  FillWelcome(*model, out->emplace_back().mutable_welcome());
}

void Session::OnHello(const v1::Hello& hello, std::vector<v1::ServerMessage>* out) {
  const std::string where = "frame " + std::to_string(frames_) + ": ";
  if (observer_) {
    Close(v1::Error::BAD_MESSAGE, where + "hello from an observer (a connection is either)",
          "bad hello", out);
    return;
  }
  if (model_) {
    Error(v1::Error::BAD_MESSAGE,
          where + "a second hello (the session is already open with model " + model_->info.Id() +
              "; ignored)",
          out);
    return;
  }
  if (!Admitted("hello", hello.protocol_version(), hello.auth_token(), where, out)) return;
  std::shared_ptr<const ServedModel> model = models_();
  if (!hello.model_name().empty() && hello.model_name() != model->info.Id() &&
      hello.model_name() != model->info.kind) {
    Close(v1::Error::UNKNOWN_MODEL,
          where + "hello.model_name '" + Quoted(hello.model_name()) +
              "' is not served here (this daemon " + "serves " + model->info.Id() +
              "; leave model_name empty for it)",
          "unknown model", out);
    return;
  }
  double lateness = options_.lateness_seconds;
  if (hello.has_lateness_s()) {
    lateness = hello.lateness_s();
    if (!(lateness >= 0 && lateness <= options_.max_lateness_seconds)) {
      Close(v1::Error::BAD_MESSAGE,
            where + "hello.lateness_s is " + Num(lateness) + ": expected 0 to " +
                Num(options_.max_lateness_seconds) + " s (Welcome.limits.max_lateness_s)",
            "bad lateness", out);
      return;
    }
  }
  lateness_ = lateness;
  BlockIntegrator::Options integration;
  integration.lateness_seconds = lateness;
  if (hello.has_complete_from_t()) {
    if (!std::isfinite(hello.complete_from_t()) ||
        std::fabs(hello.complete_from_t()) > kMaxTimestampSeconds) {
      Close(v1::Error::BAD_MESSAGE,
            where + "hello.complete_from_t is " + Num(hello.complete_from_t()) +
                ": expected a finite time within +-1e12 s",
            "bad complete_from_t", out);
      return;
    }
    integration.complete_from_t = hello.complete_from_t();
  }
  integrator_ = BlockIntegrator(integration);
  model_ = std::move(model);
  for (StreamId id : kAllStreams) {
    transforms_[StreamIndex(id)] = StreamTransform(model_->info.input, id);
  }
  robot_id_ = hello.robot_id();
  session_id_ = hello.session_id();
  assembler_ = std::make_unique<WindowAssembler>(model_->info.spec);
  scorer_state_ = model_->scorer->NewState();
  window_.resize(static_cast<size_t>(model_->info.spec.blocks()) * kNumBlockFeatures);

  v1::Welcome* w = out->emplace_back().mutable_welcome();
  FillWelcome(*model_, w);
  FillSchema(model_->info.input, model_->info.dialog, w);
  w->set_lateness_s(lateness_);
  const std::array<bool, kNumStreams> read = StreamsRead(model_->info);
  const double grace = options_.stream_grace_seconds > 0 ? options_.stream_grace_seconds : 0;
  w->set_stream_grace_s(grace);
  for (StreamId id : kAllStreams) {
    StreamWatch& watch = watch_[StreamIndex(id)];
    watch = StreamWatch{};
    watch.read = read[StreamIndex(id)];
    if (watch.read) w->add_reads_streams(static_cast<v1::Stream>(static_cast<int>(id)));
    watch.grace = watch.read ? grace : 0;
    // Between two utterances there is no dialog sample by design (features.h DialogFeatures).
    if (id == StreamId::kDialog && grace > 0 &&
        model_->info.dialog == DialogFeatures::kUtteranceDuration) {
      watch.grace = std::max(grace, kSparseDialogGraceSeconds);
    }
  }
}

void Session::OnSamples(const DecodedSamples& samples, int64_t received_us,
                        std::vector<v1::ServerMessage>* out) {
  if (observer_) {
    samples_rejected_ += static_cast<uint64_t>(samples.samples.size());
    Close(v1::Error::BAD_MESSAGE,
          "frame " + std::to_string(frames_) + ": samples from an observer (it only reads)",
          "observer sent samples", out);
    return;
  }
  if (!model_) {
    samples_rejected_ += static_cast<uint64_t>(samples.samples.size());
    Error(v1::Error::BAD_MESSAGE,
          "frame " + std::to_string(frames_) + ": samples before hello (" +
              std::to_string(samples.samples.size()) + " samples ignored; send hello first)",
          out);
    return;
  }
  const uint32_t per_block = options_.max_samples_per_second / 2;
  for (size_t i = 0; i < samples.samples.size() && !closed_; ++i) {
    const DecodedSample& in = samples.samples[i];
    ++samples_received_;
    // The sample's place for an error message, formatted only when there is an error: formatting
    // it (a double among it) for every sample took a fifth of the daemon's CPU under load
    // (sed_bench (c), docs/performance.md).
    const StreamInfo* where_stream = nullptr;
    auto where = [&] {
      std::string w = "frame " + std::to_string(frames_) + " sample " + std::to_string(i);
      if (where_stream != nullptr) {
        w += std::string(" (stream ") + where_stream->name + ", t=" + Num(in.t) + ")";
      }
      return w;
    };
    auto reject = [&](v1::Error::Code code, const std::string& what) {
      ++samples_rejected_;
      Error(code, where() + ": " + what + " (sample dropped)", out);
    };
    StatusOr<StreamId> stream = StreamFromNumber(in.stream);
    if (!stream.ok()) {
      reject(v1::Error::BAD_SAMPLE, "unknown stream " + std::to_string(in.stream) +
                                        " (expected 1 robot, 2 openface, 3 opensmile, 4 dialog)");
      continue;
    }
    const StreamInfo& info = GetStreamInfo(*stream);
    where_stream = &info;
    // Checked where they arrived (a wrong width is refused before any value is read), then copied
    // value by value: reading back a libc memcpy's overlapping wide stores stalled the loads
    // that followed. The values past the stream's width are a previous sample's: nothing uses
    // them.
    Status valid = ValidateSample(*stream, static_cast<int>(in.value_count), in.values, in.t);
    if (!valid.ok()) {
      reject(v1::Error::BAD_SAMPLE, valid.message());
      continue;
    }
    Sample& s = sample_;
    s.stream = *stream;
    s.t = in.t;
    for (int v = 0; v < info.width; ++v) {
      std::memcpy(&s.values[v], in.values + 4 * v, sizeof(float));
    }
    s.missing_mask = in.missing_mask;
    if (info.width < 64 && (in.missing_mask >> info.width) != 0) {
      reject(v1::Error::BAD_SAMPLE, "missing_mask has bits set beyond the stream's " +
                                        std::to_string(info.width) + " values");
      continue;
    }
    const int64_t block = BlockIndexOf(in.t);
    if (block != rate_block_) {
      rate_block_ = block;
      rate_count_ = 0;
    }
    if (++rate_count_ > per_block) {
      // One error per block, not per sample: the flood is the problem.
      ++samples_rejected_;
      if (rate_count_ == per_block + 1) {
        Error(v1::Error::RESOURCE_EXHAUSTED,
              where() + ": more than " + std::to_string(per_block) + " samples in the block at " +
                  Num(static_cast<double>(block) * kBlockSeconds) + " s (limit " +
                  std::to_string(options_.max_samples_per_second) +
                  " samples per second of robot time; the rest of this block is dropped)",
              out);
      }
      continue;
    }
    // The robot sends its tools' values; the model takes them through the transforms training
    // applied (AU / 5, logs), by the same arithmetic. Streams without a transform skip the call.
    if (const StreamTransform& transform = transforms_[StreamIndex(s.stream)]; transform.any()) {
      if (Status mapped = transform.Apply(&s); !mapped.ok()) {
        reject(v1::Error::BAD_SAMPLE, mapped.message());
        continue;
      }
    }
    bool late = false;
    Status added = integrator_.Add(s, &closed_blocks_, &late);
    if (late) {
      CountLate(in.t, info);
      continue;
    }
    if (!added.ok()) {
      reject(v1::Error::BAD_SAMPLE, added.message());
      continue;
    }
    // Taken into a block: the stream is present for the model (late samples never reach it).
    const bool first = !any_sample_;
    if (first) {
      any_sample_ = true;
      first_t_ = newest_t_ = s.t;
    }
    newest_t_ = std::max(newest_t_, s.t);
    StreamWatch& watch = watch_[StreamIndex(s.stream)];
    watch.last_t = watch.seen ? std::max(watch.last_t, s.t) : s.t;
    watch.seen = true;
    ++watch.taken;
    EmitDecisions(received_us, out);
    // One comparison per sample: the notices are due at the first sample past a deadline. Nothing
    // follows a Goodbye (a scorer error may have closed the session at max_errors).
    if (!closed_ && (first || watch.absent || newest_t_ >= next_notice_t_)) CheckStreams(out);
  }
}

void Session::CheckStreams(std::vector<v1::ServerMessage>* out) {
  next_notice_t_ = INFINITY;
  for (StreamId id : kAllStreams) {
    StreamWatch& watch = watch_[StreamIndex(id)];
    if (watch.grace <= 0) continue;
    const char* name = GetStreamInfo(id).name;
    const double since = watch.seen ? watch.last_t : first_t_;
    if (watch.absent && watch.taken > watch.taken_at_absence) {
      watch.absent = false;
      v1::StreamNotice* n = out->emplace_back().mutable_notice();
      n->set_kind(v1::StreamNotice::RESUMED);
      n->set_stream(static_cast<v1::Stream>(static_cast<int>(id)));
      n->set_t(watch.last_t);
      n->set_last_t(watch.absent_from);
      n->set_ever(watch.taken_at_absence > 0);
      n->set_count(watch.absences);
      n->set_message(std::string("stream ") + name + " resumed at t=" + Num(watch.last_t) +
                     " (absent since t=" + Num(watch.absent_from) + ")");
    } else if (!watch.absent && newest_t_ - since >= watch.grace) {
      watch.absent = true;
      watch.absent_from = since;
      watch.taken_at_absence = watch.taken;
      ++watch.absences;
      v1::StreamNotice* n = out->emplace_back().mutable_notice();
      n->set_kind(v1::StreamNotice::ABSENT);
      n->set_stream(static_cast<v1::Stream>(static_cast<int>(id)));
      n->set_t(newest_t_);
      n->set_last_t(since);
      n->set_ever(watch.seen);
      n->set_count(watch.absences);
      n->set_message(std::string("stream ") + name + ": no sample for " + Num(newest_t_ - since) +
                     " s of robot time (" +
                     (watch.seen ? "the last at t=" + Num(since)
                                 : "none since the session's first sample at t=" + Num(since)) +
                     ", grace " + Num(watch.grace) + " s); the model reads it, so decisions are " +
                     "made with its values missing until it comes back");
    }
    if (!watch.absent) {
      next_notice_t_ =
          std::min(next_notice_t_, (watch.seen ? watch.last_t : first_t_) + watch.grace);
    }
  }
}

void Session::CountLate(double t, const StreamInfo& info) {
  ++samples_rejected_;
  ++samples_late_;
  assembler_->CountLate(BlockIndexOf(t));
  if (!options_.on_late) return;
  last_late_stream_ = info.name;
  last_late_t_ = t;
  last_late_closed_before_ = static_cast<double>(integrator_.next_block()) * kBlockSeconds;
  const int64_t now = options_.now_us();
  if (late_reported_us_ != INT64_MIN &&
      now - late_reported_us_ < int64_t{options_.late_log_interval_ms} * 1000) {
    return;  // counted; the next report (or the Goodbye) carries it
  }
  late_reported_us_ = now;
  ReportLate();
}

void Session::ReportLate() {
  if (!options_.on_late || samples_late_ == samples_late_reported_) return;
  samples_late_reported_ = samples_late_;
  options_.on_late(samples_late_,
                   std::string("stream ") + last_late_stream_ + " t=" + Num(last_late_t_) +
                       " after blocks before t=" + Num(last_late_closed_before_) + " closed");
}

void Session::OnEnd(int64_t received_us, std::vector<v1::ServerMessage>* out) {
  if (model_) {
    integrator_.Finish(&closed_blocks_);
    EmitDecisions(received_us, out);
  }
  closed_ = true;
  Goodbye(observer_ ? "observer left" : "end of session", out);
}

void Session::EmitDecisions(int64_t received_us, std::vector<v1::ServerMessage>* out) {
  for (const Block& block : closed_blocks_) {
    if (!assembler_->Push(block)) continue;
    assembler_->CopyWindow(window_.data());
    const int64_t first_block = assembler_->last().index - (model_->info.spec.blocks() - 1);
    StatusOr<float> p = model_->scorer->Score(window_.data(), first_block, scorer_state_.get());
    if (!p.ok()) {
      Error(v1::Error::INTERNAL,
            "no decision for the window ending at block " + Num(block.start()) +
                " s: " + p.status().message(),
            out);
      continue;
    }
    v1::Decision* d = out->emplace_back().mutable_decision();
    const double t = assembler_->last().start();
    d->set_t(t);
    d->set_t_label(t - model_->info.spec.eta);
    d->set_p_sed(*p);
    d->set_label(DecidesSed(*p, model_->info.threshold, model_->info.tie_rule) ? 1 : 0);
    d->set_missing_fraction(static_cast<float>(assembler_->MissingFraction()));
    const WindowProvenance provenance = assembler_->Provenance();
    for (float c : provenance.coverage) d->add_coverage(c);
    d->set_partial(provenance.partial);
    d->set_late_samples(provenance.late);
    const int64_t spent = options_.now_us() - received_us;
    d->set_server_us(static_cast<uint32_t>(spent < 0 ? 0 : spent));
    ++decisions_sent_;
  }
  closed_blocks_.clear();
}

void Session::Error(v1::Error::Code code, const std::string& message,
                    std::vector<v1::ServerMessage>* out) {
  if (errors_sent_ + 1 >= options_.max_errors) {
    Close(v1::Error::RESOURCE_EXHAUSTED,
          message + "; and that is error " + std::to_string(errors_sent_ + 1) +
              ", the most a session may cause",
          "too many errors", out);
    return;
  }
  ++errors_sent_;
  v1::Error* e = out->emplace_back().mutable_error();
  e->set_code(code);
  e->set_message(message);
  e->set_fatal(false);
}

void Session::Fail(v1::Error::Code code, const std::string& message,
                   std::vector<v1::ServerMessage>* out) {
  if (closed_) return;
  Close(code, message, v1::Error::Code_Name(code), out);
}

void Session::Shutdown(std::vector<v1::ServerMessage>* out) {
  if (closed_) return;
  Close(v1::Error::SHUTTING_DOWN, "the daemon is shutting down", "shutting down", out);
}

void Session::Close(v1::Error::Code code, const std::string& message, const std::string& reason,
                    std::vector<v1::ServerMessage>* out) {
  ++errors_sent_;
  v1::Error* e = out->emplace_back().mutable_error();
  e->set_code(code);
  e->set_message(message);
  e->set_fatal(true);
  closed_ = true;
  Goodbye(reason, out);
}

void Session::Goodbye(const std::string& reason, std::vector<v1::ServerMessage>* out) {
  ReportLate();
  v1::Goodbye* g = out->emplace_back().mutable_goodbye();
  g->set_samples_late(samples_late_);
  g->set_decisions_sent(decisions_sent_);
  g->set_samples_received(samples_received_);
  g->set_samples_rejected(samples_rejected_);
  g->set_reason(reason);
}

}  // namespace sed
