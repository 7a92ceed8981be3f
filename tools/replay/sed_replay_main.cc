// sed_replay: a robot simulator. Streams one interaction's raw samples (the values of the columns
// the daemon's Welcome names, as the files hold them: train/corpus/include/sedmon/corpus.h
// LoadInteractionSamples with CorpusOptions::raw_columns; all streams merged in time order) to a
// sed_daemon, in real time or as fast as possible, several samples per message (all those of the
// same --batch-ms of robot time), prints each decision as it arrives beside both annotators' labels
// of block t_label, and ends with a summary (decisions, agreement with the annotation, latency p50
// / p99). Latency is measured from sending the message that holds the sample closing the decision's
// block to receiving the decision.
#include <CLI/CLI.hpp>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <string>
#include <thread>
#include <vector>

#include "sedmon/cli_main.h"
#include "sedmon/client.h"
#include "sedmon/corpus.h"
#include "sedmon/labels.h"
#include "sedmon/token_file.h"

namespace {

using Clock = std::chrono::steady_clock;

struct Row {
  double t, t_label;
  float p_sed;
  uint32_t label;
  int64_t latency_us;
  uint32_t server_us;
  int a1, a2;              // annotators' labels of block t_label: -1 not usable, 0, 1
  std::string provenance;  // sed::ProvenanceCsvFields
};

struct SentMessage {
  double max_t;  // largest sample time in the message
  Clock::time_point sent;
};

double Percentile(std::vector<int64_t> v, double q) {
  if (v.empty()) return 0;
  std::sort(v.begin(), v.end());
  const size_t k = static_cast<size_t>(std::ceil(q * static_cast<double>(v.size()))) - 1;
  return static_cast<double>(v[std::min(k, v.size() - 1)]);
}

// The Welcome's source columns of every value, with no transform: what reads the tools' files as
// a robot's tools give their values.
sed::StatusOr<sed::InputMapping> RawColumnsOf(const sed::v1::Welcome& w) {
  sed::InputMapping columns = sed::InputMapping::Default().Untransformed();
  for (const sed::v1::StreamSchema& s : w.schema()) {
    SED_ASSIGN_OR_RETURN(sed::StreamId id, sed::StreamFromNumber(static_cast<int>(s.stream())));
    const sed::StreamInfo& info = sed::GetStreamInfo(id);
    if (s.source_columns_size() != info.width) {
      return sed::Status::InvalidArgument(
          std::string("the daemon's Welcome names ") + std::to_string(s.source_columns_size()) +
          " source columns for stream " + info.name + ", expected " + std::to_string(info.width) +
          " (a daemon older than raw tool values?)");
    }
    for (int i = 0; i < info.width; ++i) {
      columns.at(info.first_feature + i).column = s.source_columns(i);
    }
  }
  return columns;
}

[[noreturn]] void Die(const std::string& message, int code = sed::cli::kExitRuntimeError) {
  std::fprintf(stderr, "sed_replay: error: %s\n", message.c_str());
  std::exit(code);
}

// A flag value main() rejects: exit 2, as for CLI11's own parse errors.
[[noreturn]] void DieUsage(const std::string& message) {
  Die(message + " (see --help)", sed::cli::kExitUsage);
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"sed_replay: streams an interaction of a corpus to sed_daemon like a robot"};
  std::string corpus, interaction, speed = "1", connect = "127.0.0.1:7450", out;
  std::string auth_token_file, robot_id = "sed_replay";
  sed::ClientOptions tls;  // the TLS fields only
  double batch_ms = 100;
  bool quiet = false;
  double lateness_s = -1;
  std::string label_point = "centre", tbd_cut = "segment";
  std::string opensmile_mapping = "default";
  sed::cli::AddVersionFlag(app, "sed_replay");
  app.add_option("--corpus", corpus, "Corpus folder")->required();
  app.add_option("--interaction", interaction, "Interaction id (folder name)")->required();
  app.add_option("--speed", speed,
                 "1 = real time, N = N times real time, max = as fast as possible")
      ->capture_default_str();
  app.add_option("--connect", connect, "Daemon address host:port")->capture_default_str();
  app.add_option("--robot-id", robot_id, "Hello.robot_id (observers and the live page show it)")
      ->capture_default_str();
  app.add_option(
      "--out", out,
      "CSV of the decisions: t,t_label,p_sed,decision,latency_us and the provenance columns");
  app.add_option("--batch-ms", batch_ms, "Robot time per message")
      ->check(CLI::Range(1.0, 10000.0))
      ->capture_default_str();
  app.add_option("--auth-token-file", auth_token_file,
                 "Send this file's token in Hello (the daemon's --auth-token-file)");
  app.add_option("--tls-ca", tls.tls_ca_file,
                 "TLS: verify the daemon's certificate against this CA (PEM) and the host name");
  app.add_option("--tls-server-name", tls.tls_server_name,
                 "TLS: the name the daemon's certificate must have (default: the --connect host)");
  app.add_option("--tls-cert", tls.tls_cert_file,
                 "Mutual TLS: this client's certificate (PEM; the daemon's --tls-client-ca)");
  app.add_option("--tls-key", tls.tls_key_file, "Mutual TLS: the key of --tls-cert (PEM)");
  app.add_option("--lateness-s", lateness_s,
                 "Ask for this lateness in Hello (default: the daemon's --lateness-s)");
  app.add_option("--label-point", label_point,
                 "Where the agreement reads a block's label: centre or end (as train_sed)")
      ->check(CLI::IsMember({"centre", "end"}))
      ->capture_default_str();
  app.add_option("--tbd-cut", tbd_cut, "What TBD cuts out of the agreement: segment or span")
      ->check(CLI::IsMember({"segment", "span"}))
      ->capture_default_str();
  app.add_flag("--quiet", quiet, "Only the summary, not every decision");
  app.add_option("--opensmile-mapping", opensmile_mapping,
                 "How the corpus is checked before connecting: its openSMILE column mapping, as "
                 "train_sed's (a preset or a JSON file; a manifest's mapping wins); the replay "
                 "then reads the columns the daemon's Welcome names")
      ->capture_default_str();
  SED_PARSE_FLAGS(app, argc, argv);

  double factor = 0;  // 0: max
  if (speed != "max") {
    try {
      factor = std::stod(speed);
    } catch (...) {
      factor = -1;
    }
    if (!(factor > 0)) DieUsage("--speed '" + speed + "': expected 1, a positive factor, or max");
  }
  std::string host, error;
  uint16_t port = 0;
  if (sed::Status s = sed::ParseHostPort(connect, &host, &port); !s.ok()) {
    DieUsage("--connect " + s.message());
  }
  if (tls.tls_ca_file.empty() &&
      !(tls.tls_server_name.empty() && tls.tls_cert_file.empty() && tls.tls_key_file.empty())) {
    DieUsage("--tls-server-name, --tls-cert and --tls-key need --tls-ca");
  }
  if (tls.tls_cert_file.empty() != tls.tls_key_file.empty()) {
    DieUsage("--tls-cert and --tls-key go together");
  }
  sed::ClientOptions client_options = tls;
  if (!auth_token_file.empty() &&
      !sed::ReadTokenFile(auth_token_file, &client_options.auth_token, &error)) {
    DieUsage("--auth-token-file: " + error);
  }

  // Before any daemon is asked: the output, then the corpus, read as train_sed reads it (every
  // file parsed, every annotation checked), so that a bad corpus exits 1 with no connection.
  if (sed::Status s = sed::cli::CheckOutputs({{"--out", out}}); !s.ok()) Die(s.ToString());
  {
    sed::CorpusOptions check;
    check.opensmile_mapping = opensmile_mapping;
    auto checked = sed::LoadInteractionSamples(corpus, interaction, check);
    if (!checked.ok()) Die(checked.status().ToString());
    if (checked->samples.empty()) Die("interaction " + interaction + " has no samples");
  }
  sed::Client client(client_options);
  if (sed::Status s = client.Connect(host, port, /*timeout_ms=*/5000); !s.ok()) Die(s.message());
  sed::v1::Hello hello;
  hello.set_protocol_version(1);
  hello.set_robot_id(robot_id);
  hello.set_session_id(interaction);
  if (lateness_s >= 0) hello.set_lateness_s(lateness_s);
  if (sed::Status s = client.Hello(hello, /*timeout_ms=*/10000); !s.ok()) Die(s.message());
  const sed::v1::Welcome& w = client.welcome();

  // As a robot does: the files' raw values, from the columns the Welcome names, with no conversion
  // of ours (the daemon applies the model's transforms).
  sed::CorpusOptions copts;
  auto columns = RawColumnsOf(w);
  if (!columns.ok()) Die(columns.status().ToString());
  copts.raw_columns = *columns;
  // The DIALOG values as this model defines them; a daemon before the field sends none.
  if (!w.dialog_features().empty()) {
    auto dialog = sed::ParseDialogFeatures(w.dialog_features());
    if (!dialog.ok()) Die("the daemon's Welcome.dialog_features: " + dialog.status().message());
    copts.dialog = *dialog;
  }
  auto point = sed::ParseLabelPoint(label_point);
  if (!point.ok()) DieUsage("--label-point: " + point.status().message());
  copts.labels.point = *point;
  auto cut = sed::ParseTbdCut(tbd_cut);
  if (!cut.ok()) DieUsage("--tbd-cut: " + cut.status().message());
  copts.labels.tbd_cut = *cut;
  auto loaded = sed::LoadInteractionSamples(corpus, interaction, copts);
  if (!loaded.ok()) Die(loaded.status().ToString());
  const std::vector<sed::Sample>& samples = loaded->samples;
  if (samples.empty()) Die("interaction " + interaction + " has no samples");
  const auto& annotators = loaded->info.annotators;
  std::fprintf(
      stderr,
      "sed_replay: %s: %zu samples, %.1f s; model %s (tau %g s, eta %g s, threshold %.4f)\n",
      interaction.c_str(), samples.size(), samples.back().t - samples.front().t,
      w.model_id().c_str(), w.tau(), w.eta(), w.threshold());

  std::vector<SentMessage> sent;
  std::vector<Row> rows;
  Clock::time_point end_sent{};
  bool ended = false, goodbye = false;
  int errors = 0;
  auto label_of = [&](int which, double t_label) -> int {
    const auto& a = annotators[which];
    if (!a) return -1;
    const int64_t b = sed::BlockIndexOf(t_label + 1e-9);
    const auto& other = annotators[1 - which];
    return sed::AnnotatorBlockLabels(*a, other ? &*other : nullptr, b, 1, copts.labels)[0];
  };
  auto handle = [&](const sed::v1::ServerMessage& m, Clock::time_point now) {
    if (m.has_decision()) {
      const sed::v1::Decision& d = m.decision();
      // The block [t, t + 0.5) closed with the first sample at or after t + 0.5 + lateness.
      const double closes = d.t() + sed::kBlockSeconds + w.lateness_s();
      auto it = std::lower_bound(sent.begin(), sent.end(), closes,
                                 [](const SentMessage& s, double x) { return s.max_t < x; });
      const Clock::time_point from = it != sent.end() ? it->sent : end_sent;
      Row r{d.t(),
            d.t_label(),
            d.p_sed(),
            d.label(),
            std::chrono::duration_cast<std::chrono::microseconds>(now - from).count(),
            d.server_us(),
            label_of(0, d.t_label()),
            label_of(1, d.t_label()),
            sed::ProvenanceCsvFields(d)};
      rows.push_back(r);
      if (!quiet) {
        std::printf("t=%8.1f t_label=%8.1f p_sed=%.4f label=%u  a1=%2d a2=%2d  latency=%6lld us\n",
                    r.t, r.t_label, r.p_sed, r.label, r.a1, r.a2,
                    static_cast<long long>(r.latency_us));
        std::fflush(stdout);
      }
    } else if (m.has_error()) {
      ++errors;
      std::fprintf(
          stderr, "sed_replay: daemon %s error %s: %s\n", m.error().fatal() ? "fatal" : "non-fatal",
          sed::v1::Error::Code_Name(m.error().code()).c_str(), m.error().message().c_str());
    } else if (m.has_notice()) {
      // A stream the model reads is not in the corpus files (or has a hole): the decisions are
      // made without it, and offline predict would have imputed it the same way.
      std::fprintf(stderr, "sed_replay: session %s: %s\n", interaction.c_str(),
                   sed::DescribeNotice(m.notice()).c_str());
    } else if (m.has_goodbye()) {
      goodbye = true;
      std::fprintf(stderr,
                   "sed_replay: goodbye: %s (%llu decisions, %llu samples, %llu rejected, %llu "
                   "of them late)\n",
                   m.goodbye().reason().c_str(),
                   static_cast<unsigned long long>(m.goodbye().decisions_sent()),
                   static_cast<unsigned long long>(m.goodbye().samples_received()),
                   static_cast<unsigned long long>(m.goodbye().samples_rejected()),
                   static_cast<unsigned long long>(m.goodbye().samples_late()));
    }
  };
  auto drain = [&](int timeout_ms) {
    sed::v1::ServerMessage m;
    for (;;) {
      const auto read = client.Read(&m, timeout_ms);
      if (!read.ok()) Die(read.status().message());
      const sed::Client::ReadResult r = *read;
      if (r == sed::Client::ReadResult::kMessage) {
        handle(m, Clock::now());
        if (goodbye) return false;
        timeout_ms = 0;
        continue;
      }
      if (r == sed::Client::ReadResult::kTimeout) return true;
      return false;  // closed
    }
  };

  const double t0 = samples.front().t;
  const double batch_s = batch_ms / 1000.0;
  const Clock::time_point start = Clock::now();
  size_t i = 0;
  bool open = true;
  while (i < samples.size() && open) {
    const int64_t batch = static_cast<int64_t>(std::floor((samples[i].t - t0) / batch_s));
    sed::v1::Samples msg;
    double max_t = samples[i].t;
    for (; i < samples.size() &&
           static_cast<int64_t>(std::floor((samples[i].t - t0) / batch_s)) == batch;
         ++i) {
      const sed::Sample& s = samples[i];
      const int width = sed::GetStreamInfo(s.stream).width;
      sed::v1::Sample* out_s = msg.add_samples();
      out_s->set_stream(static_cast<sed::v1::Stream>(static_cast<int>(s.stream)));
      out_s->set_t(s.t);
      for (int k = 0; k < width; ++k) out_s->add_values(s.values[k]);
      out_s->set_missing_mask(s.missing_mask);
      max_t = std::max(max_t, s.t);
    }
    if (factor > 0) {
      // A robot sends a batch when its last sample has been observed.
      const auto due =
          start + std::chrono::microseconds(static_cast<int64_t>((max_t - t0) / factor * 1e6));
      for (;;) {
        const auto now = Clock::now();
        if (now >= due) break;
        const int wait_ms = static_cast<int>(
            std::chrono::duration_cast<std::chrono::milliseconds>(due - now).count());
        if (wait_ms <= 0) {
          std::this_thread::sleep_until(due);
          break;
        }
        if (!drain(wait_ms)) {
          open = false;
          break;
        }
      }
      if (!open) break;
    }
    sent.push_back({max_t, Clock::now()});
    if (sed::Status s = client.SendSamples(msg); !s.ok()) Die(s.message());
    open = drain(0);
  }
  if (open) {
    end_sent = Clock::now();
    const sed::Status s = client.SendEnd();
    ended = s.ok();
    if (!ended) Die(s.message());
    while (drain(10000) && !goodbye) {
    }
  }
  if (!goodbye) std::fprintf(stderr, "sed_replay: the daemon closed the session without goodbye\n");

  if (!out.empty()) {
    std::ofstream f(out);
    if (!f) Die("cannot write " + out);
    f << "t,t_label,p_sed,decision,latency_us" << sed::kProvenanceCsvColumns << "\n";
    char line[160];
    for (const Row& r : rows) {
      std::snprintf(line, sizeof line, "%.6g,%.6g,%.9g,%u,%lld", r.t, r.t_label,
                    static_cast<double>(r.p_sed), r.label, static_cast<long long>(r.latency_us));
      f << line << r.provenance << "\n";
    }
    if (!f) Die("writing " + out + " failed");
  }

  int64_t agree = 0, labelled = 0, engaged = 0, agree1 = 0, n1 = 0, agree2 = 0, n2 = 0;
  std::vector<int64_t> latency, server;
  for (const Row& r : rows) {
    latency.push_back(r.latency_us);
    server.push_back(r.server_us);
    const int lab = static_cast<int>(r.label);
    if (r.a1 >= 0) {
      ++n1;
      agree1 += lab == r.a1;
    }
    if (r.a2 >= 0) {
      ++n2;
      agree2 += lab == r.a2;
    }
    if (r.a1 >= 0 && r.a1 == r.a2) {
      ++labelled;
      agree += lab == r.a1;
      engaged += r.a1 == 0;
    }
  }
  const double elapsed = std::chrono::duration<double>(Clock::now() - start).count();
  auto pct = [](int64_t a, int64_t n) {
    return n > 0 ? 100.0 * static_cast<double>(a) / static_cast<double>(n) : 0.0;
  };
  std::printf(
      "summary: interaction %s, %zu samples in %zu messages, %.1f s of robot time in %.2f s\n",
      interaction.c_str(), samples.size(), sent.size(), samples.back().t - t0, elapsed);
  std::printf(
      "summary: %zu decisions, %d errors; agreement with the annotation %.1f%% of %lld "
      "labelled blocks (annotator 1: %.1f%% of %lld, annotator 2: %.1f%% of %lld)\n",
      rows.size(), errors, pct(agree, labelled), static_cast<long long>(labelled), pct(agree1, n1),
      static_cast<long long>(n1), pct(agree2, n2), static_cast<long long>(n2));
  // The base rate beside the agreement: most blocks are engaged, so a detector that never
  // fires agrees this often.
  std::printf(
      "summary: base rate: %.1f%% of those labelled blocks are engaged (a detector that always "
      "says "
      "engaged agrees %.1f%%)\n",
      pct(engaged, labelled), pct(engaged, labelled));
  std::printf(
      "summary: latency p50 %.0f us, p99 %.0f us, max %.0f us; server time p50 %.0f us, p99 %.0f "
      "us\n",
      Percentile(latency, 0.5), Percentile(latency, 0.99), Percentile(latency, 1.0),
      Percentile(server, 0.5), Percentile(server, 0.99));
  return goodbye ? 0 : 1;
}
