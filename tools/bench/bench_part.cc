// sed_bench's list of parts and part (d), which times LibTorch training (bench_train.h); the
// daemon-side parts are in the torch-free sed_bench_fleet (part_fleet.cc, part_soak.cc,
// part_observers.cc).
#include "bench_part.h"

#include <cstdio>

namespace sed::bench {

namespace {

// (d): the LSTM's epoch time, ours against Python PyTorch (bench_train.h). No verdict: the ratio
// is a figure, not a check.
class TrainingPart : public BenchPart {
 public:
  const char* name() const override { return "d"; }
  bool streams_to_daemon() const override { return false; }
  StatusOr<PartResult> Run(const BenchContext& c) override {
    const TrainingBenchOptions& train = c.train;
    std::printf(
        "\ntraining (d): LSTM epoch, %lld windows of [%lld, 96], batch %d, %d thread(s), %d "
        "epoch(s), load average %s\n",
        static_cast<long long>(train.windows), static_cast<long long>(train.blocks), train.batch,
        train.threads, train.epochs, LoadAverage().c_str());
    std::fflush(stdout);
    auto r = RunTrainingBench(train);
    if (!r.ok()) return Status(r.status().code(), "training: " + r.status().message());
    std::printf("%12s %12s %8s\n%12.2f %12.2f %8.2f   (python / ours; >= 1: ours no slower)\n",
                "ours_s/epoch", "python_s", "ratio", r->ours_mean_s, r->python_mean_s, r->ratio);
    PartResult out;
    out.figures["training"] = {{"windows", train.windows},
                               {"blocks", train.blocks},
                               {"batch", train.batch},
                               {"threads", train.threads},
                               {"ours_s", r->ours_s},
                               {"python_s", r->python_s},
                               {"ours_s_per_epoch", r->ours_mean_s},
                               {"python_s_per_epoch", r->python_mean_s},
                               {"ratio", r->ratio}};
    return out;
  }
};

}  // namespace

std::unique_ptr<BenchPart> MakeTrainingPart() { return std::make_unique<TrainingPart>(); }

std::vector<std::unique_ptr<BenchPart>> AllParts() {
  std::vector<std::unique_ptr<BenchPart>> parts;
  parts.push_back(MakeModelPart());
  parts.push_back(MakeFleetPart());
  parts.push_back(MakeSaturationPart());
  parts.push_back(MakePipelinePart());
  parts.push_back(MakeSoakPart());
  parts.push_back(MakeObserversPart());
  parts.push_back(MakeScaleoutPart());
  parts.push_back(MakeTrainingPart());
  return parts;
}

}  // namespace sed::bench
