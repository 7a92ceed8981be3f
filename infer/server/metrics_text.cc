#include "metrics_text.h"

#include <algorithm>
#include <cstdio>

#include "sedmon/features.h"
#include "sedmon/sed.pb.h"

namespace sed {
namespace {

// A label value with \, " and newline escaped, as the format requires.
std::string Escape(const std::string& v) {
  std::string out;
  for (char c : v) {
    if (c == '\\' || c == '"') out += '\\';
    if (c == '\n') {
      out += "\\n";
      continue;
    }
    out += c;
  }
  return out;
}

void Family(std::string* out, const char* name, const char* type, const char* help) {
  *out += std::string("# HELP sedmon_") + name + " " + help + "\n# TYPE sedmon_" + name + " " +
          type + "\n";
}

void Line(std::string* out, const char* name, const std::string& labels, double value) {
  char number[40];
  std::snprintf(number, sizeof number, "%.17g", value);
  *out += std::string("sedmon_") + name + (labels.empty() ? "" : "{" + labels + "}") + " " +
          number + "\n";
}

void Counter(std::string* out, const char* name, const char* help, uint64_t value) {
  Family(out, name, "counter", help);
  Line(out, name, "", static_cast<double>(value));
}

}  // namespace

std::string PrometheusText(const MetricsInput& in) {
  const ServerStats& s = in.stats;
  std::string out;
  Family(&out, "sessions_open", "gauge", "Sessions (connections) open now.");
  Line(&out, "sessions_open", "", static_cast<double>(s.sessions_open));
  Counter(&out, "sessions_total", "Sessions accepted since the start, refused ones included.",
          s.sessions_total);
  Counter(&out, "sessions_rejected_total",
          "Sessions refused at admission (--max-sessions, --max-sessions-per-peer).",
          s.sessions_rejected);
  Counter(&out, "decisions_total", "Decisions sent.", s.decisions);
  Counter(&out, "samples_received_total", "Samples received.", s.samples_received);
  Family(&out, "samples_rejected_total", "counter",
         "Samples rejected, by reason: late (after their block closed, beyond the session's "
         "lateness) or invalid (any other reason: bad timestamp, width, value).");
  Line(&out, "samples_rejected_total", "reason=\"late\"", static_cast<double>(s.samples_late));
  Line(&out, "samples_rejected_total", "reason=\"invalid\"",
       static_cast<double>(s.samples_rejected - std::min(s.samples_rejected, s.samples_late)));
  Family(&out, "errors_total", "counter",
         "Error messages sent to clients, by code (proto/sed.proto).");
  for (size_t k = 0; k < s.errors_by_code.size(); ++k) {
    const std::string name = v1::Error::Code_IsValid(static_cast<int>(k))
                                 ? v1::Error::Code_Name(static_cast<v1::Error::Code>(k))
                                 : "OTHER";
    Line(&out, "errors_total", "code=\"" + name + "\"", static_cast<double>(s.errors_by_code[k]));
  }
  Family(&out, "stream_absent_total", "counter",
         "StreamNotice ABSENT sent to sessions, by stream: a stream the model reads had no "
         "sample for --stream-grace-s seconds of robot time (proto/sed.proto StreamNotice).");
  for (StreamId id : kAllStreams) {
    Line(&out, "stream_absent_total", std::string("stream=\"") + GetStreamInfo(id).name + "\"",
         static_cast<double>(s.streams_absent[static_cast<size_t>(StreamIndex(id))]));
  }
  Family(&out, "decision_server_seconds", "histogram",
         "Time in the daemon from the sample that closed a decision's block to the decision "
         "(Decision.server_us); the session's lateness wait comes before it and is not included.");
  uint64_t cumulative = 0;
  for (size_t k = 0; k < s.server_us_buckets.size(); ++k) {
    cumulative += s.server_us_buckets[k];
    char le[32];
    if (k < ConnectionCounters::kServerUsBuckets.size())
      std::snprintf(le, sizeof le, "le=\"%g\"", ConnectionCounters::kServerUsBuckets[k] * 1e-6);
    else
      std::snprintf(le, sizeof le, "le=\"+Inf\"");
    Line(&out, "decision_server_seconds_bucket", le, static_cast<double>(cumulative));
  }
  Line(&out, "decision_server_seconds_sum", "", static_cast<double>(s.server_us_sum) * 1e-6);
  Line(&out, "decision_server_seconds_count", "", static_cast<double>(cumulative));
  Counter(&out, "frames_total", "Protocol frames received.", s.frames);
  Counter(&out, "received_bytes_total", "Bytes received.", s.bytes_in);
  Counter(&out, "sent_bytes_total", "Bytes sent.", s.bytes_out);
  Counter(&out, "unsent_messages_total", "Messages still queued when their connection closed.",
          s.unsent);
  Counter(&out, "backpressure_total", "Times a session's send queue was full.", s.backpressure);
  Counter(&out, "idle_timeouts_total", "Sessions closed for silence (--idle-timeout-s).",
          s.idle_timeouts);
  Counter(&out, "frame_timeouts_total",
          "Sessions closed with a frame begun and not whole in time (--frame-timeout-s).",
          s.frame_timeouts);
  Counter(&out, "slow_readers_total", "Sessions closed because they did not read their decisions.",
          s.slow_readers);
  Counter(&out, "tls_handshake_failures_total", "TLS handshakes that failed.",
          s.tls_handshake_failures);
  Counter(&out, "accept_failures_total", "Failed accepts (e.g. out of file descriptors).",
          s.accept_failures);
  Counter(&out, "proxy_headers_total",
          "PROXY v2 headers taken from --proxy-protocol-from balancers.", s.proxy_headers);
  Counter(&out, "proxy_header_failures_total",
          "Connections from balancers closed for a malformed, late or cut-short PROXY header.",
          s.proxy_header_failures);
  Family(&out, "observers", "gauge", "Observers open (Observe over TCP, live pages' streams).");
  Line(&out, "observers", "", static_cast<double>(s.observers));
  Counter(&out, "observers_dropped_total", "Observers dropped for falling behind.",
          s.observers_dropped);
  Counter(&out, "observer_writes_total",
          "Socket writes to observer connections (each carries every event pending then).",
          s.observer_writes);
  Counter(&out, "observer_events_total", "Events written to observer connections.",
          s.observer_events);
  Family(&out, "model_reloads_total", "counter", "Model reloads (SIGHUP), by result.");
  Line(&out, "model_reloads_total", "result=\"ok\"", static_cast<double>(in.reloads_ok));
  Line(&out, "model_reloads_total", "result=\"failed\"", static_cast<double>(in.reloads_failed));
  Family(&out, "model_info", "gauge", "The model new sessions get (value 1), by its labels.");
  char numbers[160];
  std::snprintf(numbers, sizeof numbers, ",tau=\"%g\",eta=\"%g\",threshold=\"%.6g\"", in.tau,
                in.eta, in.threshold);
  Line(&out, "model_info",
       "model=\"" + Escape(in.model_id) + "\",kind=\"" + Escape(in.model_kind) + "\",scorer=\"" +
           Escape(in.scorer) + "\"" + numbers,
       1);
  Family(&out, "uptime_seconds", "gauge", "Seconds since the daemon started serving.");
  Line(&out, "uptime_seconds", "", in.uptime_seconds);
  return out;
}

}  // namespace sed
