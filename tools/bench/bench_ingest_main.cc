// bench_ingest: time and memory of ingesting a corpus (parse every file, integrate into blocks,
// label), the issue-3 target being the full-size synthetic corpus in under 20 s and 2 GB here.
//   bench_ingest [--corpus DIR] [--threads N] [--json FILE]
// Without --corpus it generates the full-size synthetic corpus (seed 1) in /tmp/sedmon_bench_corpus
// once and reuses it.
#include <sys/resource.h>

#include <CLI/CLI.hpp>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <nlohmann/json.hpp>

#include "sedmon/cli_main.h"
#include "sedmon/corpus.h"
#include "sedmon/synth.h"

namespace {

double PeakRssMb() {
  rusage ru{};
  getrusage(RUSAGE_SELF, &ru);
  return static_cast<double>(ru.ru_maxrss) / 1024.0;
}

uint64_t FolderBytes(const std::string& dir) {
  uint64_t total = 0;
  for (const auto& e : std::filesystem::recursive_directory_iterator(dir)) {
    if (e.is_regular_file()) total += e.file_size();
  }
  return total;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{
      "bench_ingest: time and peak memory of loading a corpus through the feature pipeline"};
  std::string corpus = "/tmp/sedmon_bench_corpus", json;
  int threads = 0;
  app.add_option("--corpus", corpus, "Corpus folder (generated full-size synthetic if absent)")
      ->capture_default_str();
  app.add_option("--threads", threads, "Loader threads (0 = all cores)")->capture_default_str();
  app.add_option("--json", json, "Write the figures as JSON to this file ('-': stdout)");
  sed::cli::AddVersionFlag(app, "bench_ingest");
  SED_PARSE_FLAGS(app, argc, argv);
  // The report's path before any work (sedmon/cli_main.h CheckOutputs).
  if (sed::Status s = sed::cli::CheckOutputs({{"--json", json}}); !s.ok()) {
    std::fprintf(stderr, "bench_ingest: error: %s\n", s.ToString().c_str());
    return sed::cli::kExitRuntimeError;
  }

  if (!std::filesystem::exists(corpus)) {
    std::fprintf(stderr, "generating the full-size synthetic corpus in %s ...\n", corpus.c_str());
    sed::SynthOptions o;
    sed::Status s = sed::WriteSynthCorpus(o, corpus, nullptr);
    if (!s.ok()) {
      std::fprintf(stderr, "bench_ingest: %s\n", s.ToString().c_str());
      return 1;
    }
  }
  const double rss_before = PeakRssMb();
  const uint64_t bytes = FolderBytes(corpus);
  sed::CorpusOptions options;
  options.threads = threads;
  const auto start = std::chrono::steady_clock::now();
  auto loaded = sed::LoadCorpus(corpus, options);
  const double seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  if (!loaded.ok()) {
    std::fprintf(stderr, "bench_ingest: %s\n", loaded.status().ToString().c_str());
    return 1;
  }
  int64_t blocks = 0;
  for (const auto& d : *loaded) blocks += static_cast<int64_t>(d.blocks.size());
  const double rss = PeakRssMb();
  const double mb = static_cast<double>(bytes) / 1e6;
  FILE* text = json == "-" ? stderr : stdout;  // `--json -` takes stdout for the JSON alone
  std::fprintf(text, "%-34s %12s %10s\n", "ingest (parse + integrate + label)", "measured",
               "target");
  std::fprintf(text, "%-34s %12zu\n", "interactions", loaded->size());
  std::fprintf(text, "%-34s %12.0f\n", "input MB", mb);
  std::fprintf(text, "%-34s %12lld\n", "blocks", static_cast<long long>(blocks));
  std::fprintf(text, "%-34s %12.2f %10s\n", "wall seconds", seconds, "< 20");
  std::fprintf(text, "%-34s %12.0f\n", "MB/s", mb / seconds);
  std::fprintf(text, "%-34s %12.0f %10s\n", "peak RSS MB", rss, "< 2048");
  std::fprintf(text, "(peak RSS before loading: %.0f MB)\n", rss_before);
  if (!json.empty()) {
    nlohmann::json j = {{"interactions", loaded->size()},
                        {"input_mb", mb},
                        {"blocks", blocks},
                        {"seconds", seconds},
                        {"mb_per_s", mb / seconds},
                        {"peak_rss_mb", rss}};
    if (sed::Status s = sed::cli::WriteJsonReport(json, j); !s.ok()) {
      std::fprintf(stderr, "bench_ingest: error: %s\n", s.ToString().c_str());
      return sed::cli::kExitRuntimeError;
    }
  }
  if (seconds < 20.0 && rss < 2048.0) return sed::cli::kExitOk;
  std::fprintf(
      stderr, "bench_ingest: error: a target (wall seconds < 20, peak RSS < 2048 MB) was missed\n");
  return sed::cli::kExitRuntimeError;
}
