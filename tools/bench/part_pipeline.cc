// sed_bench part (p): the daemon's per-connection pipeline without the daemon. The byte stream of
// one saturation robot (part c: Hello, Samples frames, EndSession) goes through one Session on the
// calling thread: decoding, validation, transforms, the block integrator, the window and the
// model, as a connection drives them, without sockets, Asio or other threads. Its figure is CPU
// time per decision of this thread, far less noisy than part c's daemon on a shared machine, and
// the part of c's cost that is sedmon's own code. No verdict: its figures are timings, and the
// decision count it checks is the one c's robots must get.
#include <time.h>

#include <algorithm>
#include <cstdio>
#include <cstring>
#include <memory>
#include <string>
#include <vector>

#include "bench_part.h"
#include "sedmon/frame_codec.h"
#include "sedmon/model_loader.h"
#include "sedmon/session.h"

namespace sed::bench {
namespace {

double ThreadCpuSeconds() {
  timespec ts{};
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
  return static_cast<double>(ts.tv_sec) + 1e-9 * static_cast<double>(ts.tv_nsec);
}

class PipelinePart : public BenchPart {
 public:
  const char* name() const override { return "p"; }
  bool streams_to_daemon() const override { return false; }
  StatusOr<PartResult> Run(const BenchContext& c) override;
};

StatusOr<PartResult> PipelinePart::Run(const BenchContext& c) {
  SED_ASSIGN_OR_RETURN(std::shared_ptr<const ServedModel> model, LoadServedModel(c.model_path));
  const int window_blocks = model->info.spec.blocks();
  // 2000 messages: 200 s of robot time, 400 blocks; 5 messages a block, as in part c.
  constexpr int64_t kMessages = 2000;
  const std::string bytes = SaturationStream("bench-p", kMessages, 0);
  // The stream cut at frame boundaries into chunks of about a daemon's read (64 KiB), each copied
  // into one buffer before its frames are handled, as a read leaves them: in cache, not in the
  // 2 MB stream. The copy is not timed.
  constexpr size_t kChunkBytes = 64 * 1024;
  struct Chunk {
    size_t begin = 0, size = 0;
  };
  std::vector<Chunk> chunks;
  int64_t frame_count = 0;
  for (size_t at = 0; at < bytes.size();) {
    Frame f;
    std::string error;
    const auto* begin = reinterpret_cast<const uint8_t*>(bytes.data());
    if (DecodeFrame(begin + at, begin + bytes.size(), &f, &error) != DecodeResult::kGood) {
      return Status::Internal("the saturation stream does not decode at byte " +
                              std::to_string(at) + ": " + error);
    }
    if (chunks.empty() || chunks.back().size + f.consumed > kChunkBytes) chunks.push_back({at, 0});
    chunks.back().size += f.consumed;
    at += f.consumed;
    ++frame_count;
  }
  const int64_t expected = (kMessages + 4) / 5 - window_blocks + 1;

  cpu_set_t previous;
  if (!c.daemon_cpus.empty()) SED_RETURN_IF_ERROR(PinCpus(0, c.daemon_cpus, &previous));
  const int repeats = std::max(3, c.repeats);
  std::vector<double> us_per_decision;
  int64_t decisions = 0, errors = 0;
  // A hash of every decision's p_sed bits: two builds that decide alike to the bit print the same
  // one (a change meant to be bit for bit, e.g. a faster kernel, is checked by it).
  constexpr uint64_t kFnvOffset = 1469598103934665603ull, kFnvPrime = 1099511628211ull;
  uint64_t p_hash = kFnvOffset;
  std::vector<v1::ServerMessage> out;
  for (int r = 0; r < repeats + 1; ++r) {  // the first is a warm-up
    Session session([model] { return model; }, SessionOptions{});
    decisions = errors = 0;
    p_hash = kFnvOffset;
    double cpu = 0;
    std::vector<uint8_t> buffer(kChunkBytes);
    for (const Chunk& chunk : chunks) {
      std::memcpy(buffer.data(), bytes.data() + chunk.begin, chunk.size);
      const double t0 = ThreadCpuSeconds();
      for (size_t at = 0; at < chunk.size;) {
        Frame f;
        std::string error;
        (void)DecodeFrame(buffer.data() + at, buffer.data() + chunk.size, &f, &error);
        session.OnFrame(f.payload, f.size, 0, &out);
        at += f.consumed;
        for (const v1::ServerMessage& m : out) {
          decisions += m.has_decision() ? 1 : 0;
          errors += m.has_error() ? 1 : 0;
          if (m.has_decision()) {  // FNV-1a over the probabilities' bits
            uint32_t bits;
            const float p = m.decision().p_sed();
            std::memcpy(&bits, &p, sizeof bits);
            for (int b = 0; b < 4; ++b) p_hash = (p_hash ^ ((bits >> (8 * b)) & 0xff)) * kFnvPrime;
          }
        }
        out.clear();
      }
      cpu += ThreadCpuSeconds() - t0;
    }
    if (r > 0 && decisions > 0)
      us_per_decision.push_back(1e6 * cpu / static_cast<double>(decisions));
  }
  if (!c.daemon_cpus.empty()) SED_RETURN_IF_ERROR(RestoreThreadCpus(previous));
  if (decisions != expected || errors != 0) {
    return Status::Internal("the session gave " + std::to_string(decisions) + " decisions and " +
                            std::to_string(errors) + " errors for " + std::to_string(kMessages) +
                            " messages; expected " + std::to_string(expected) + " and 0");
  }
  const double us = Median(us_per_decision);
  const double lo = *std::min_element(us_per_decision.begin(), us_per_decision.end());
  const double hi = *std::max_element(us_per_decision.begin(), us_per_decision.end());
  const int samples = SamplesPerMessage() * 5;
  std::printf(
      "\npipeline: one Session, %lld frames of part c's robot (%d samples a decision), %d repeats, "
      "thread CPU time\n",
      static_cast<long long>(frame_count), samples, repeats);
  std::printf("%14s %16s %14s %14s\n", "us/decision", "decisions/cpu_s", "min us", "max us");
  std::printf("%14.3f %16.0f %14.3f %14.3f\n", us, 1e6 / us, lo, hi);
  char hash_text[17];
  std::snprintf(hash_text, sizeof hash_text, "%016llx", static_cast<unsigned long long>(p_hash));
  std::printf("p_sed bits of the %lld decisions, FNV-1a: %s\n", static_cast<long long>(decisions),
              hash_text);

  PartResult result;
  result.figures["pipeline"] = {
      {"messages", kMessages},     {"samples_per_decision", samples}, {"decisions", decisions},
      {"repeats", repeats},        {"us_per_decision", us},           {"us_per_decision_min", lo},
      {"us_per_decision_max", hi}, {"decisions_per_cpu_s", 1e6 / us}, {"p_sed_fnv1a", hash_text}};
  return result;
}

}  // namespace

std::unique_ptr<BenchPart> MakePipelinePart() { return std::make_unique<PipelinePart>(); }

}  // namespace sed::bench
