#pragma once
// Flags shared by the train_sed subcommands that read a corpus. Only cli_*.cc include this.

#include <CLI/CLI.hpp>
#include <algorithm>
#include <charconv>
#include <cstdio>
#include <functional>
#include <memory>
#include <string>
#include <type_traits>
#include <vector>

#include "sedmon/corpus.h"
#include "sedmon/hyper_params.h"
#include "sedmon/progress.h"
#include "sedmon/protocol.h"

namespace sed::cli {

struct CorpusFlags {
  std::string dir;
  CorpusOptions options;
  // --label-point: taken from --protocol when not given (ApplyProtocolToCorpus), in the commands
  // that have one.
  CLI::Option* label_point = nullptr;
};

namespace internal {

inline std::string PresetValueText(const std::string& v) { return v; }
inline std::string PresetValueText(bool v) { return v ? "true" : "false"; }
inline std::string PresetValueText(double v) {
  char text[32];
  std::snprintf(text, sizeof text, "%g", v);
  return text;
}
template <typename T, typename = std::enable_if_t<std::is_integral_v<T>>>
std::string PresetValueText(T v) {
  return std::to_string(v);
}

// " [sedmon: 0.001 | paper: 0.001]": the value each preset gives a flag that is not given, for
// --help (`value` reads it from a preset).
template <typename Get>
std::string PresetsHelp(Get value) {
  std::string text;
  std::vector<std::string> names = ProtocolNames();
  std::sort(names.begin(), names.end(), [](const std::string& a, const std::string& b) {
    return (a == "sedmon") > (b == "sedmon");  // ours first, then in ProtocolNames' order
  });
  for (const std::string& name : names) {
    StatusOr<Protocol> p = ProtocolPreset(name);
    if (!p.ok()) continue;
    text += (text.empty() ? " [" : " | ") + name + ": " + PresetValueText(value(*p));
  }
  return text + "]";
}

// An option whose value a library parser (string -> StatusOr<T>) checks; its message is CLI11's.
template <typename T>
CLI::Option* ParsedOption(CLI::App* cmd, const char* name, T* out,
                          StatusOr<T> (*parse)(const std::string&), const std::string& help) {
  return cmd->add_option_function<std::string>(
      name,
      [name, out, parse](const std::string& v) {
        StatusOr<T> parsed = parse(v);
        if (!parsed.ok()) throw CLI::ValidationError(name, parsed.status().message());
        *out = *parsed;
      },
      help);
}

}  // namespace internal

// How a corpus is read (labels, dialog values): every command that reads one, sweep included.
// Returns --label-point, which cv, sweep and fit take from --protocol when it is not given.
inline CLI::Option* AddCorpusReadingFlags(CLI::App* cmd, CorpusOptions* o) {
  cmd->add_flag("--merge-gaps", o->labels.merge_short_gaps,
                "Merge engaged gaps shorter than 1 s between SED segments into SED");
  cmd->add_flag("--single-annotator", o->labels_from_single_annotator,
                "Take the labels of one annotator where the other file is absent");
  // The data-side choices the paper leaves open (docs/models.md, "What the paper leaves open"),
  // parsed by the library's own parsers so that a wrong value gets their message.
  internal::ParsedOption(cmd, "--dialog", &o->dialog, ParseDialogFeatures,
                         "DIALOG values: turn-elapsed (ours: s since the turn began, 10 Hz; the "
                         "default) or utterance-duration (the authors' code: the utterance's "
                         "length, missing outside one)");
  CLI::Option* label_point = internal::ParsedOption(
      cmd, "--label-point", &o->labels.point, ParseLabelPoint,
      "Where a block's label is read: centre (its middle) or end (the authors' code; the literal "
      "reading of 'SED perceived at time t - eta'); default centre, and in cv, sweep and fit the "
      "--protocol's" +
          internal::PresetsHelp(
              [](const Protocol& p) { return std::string(LabelPointName(p.label_point)); }));
  internal::ParsedOption(cmd, "--tbd-cut", &o->labels.tbd_cut, ParseTbdCut,
                         "What TBD cuts out: segment (each TBD segment: ours, the default) or span "
                         "(first TBD to last over both annotators: the authors' code)");
  // The face file's tool (docs/corpus.md, "Py-Feat").
  internal::ParsedOption(cmd, "--face-format", &o->face_format, ParseFaceFormat,
                         "What wrote openface.csv: auto (by its header, the default), openface or "
                         "pyfeat (Py-Feat's Detector CSV)");
  cmd->add_option("--pyfeat-fps", o->pyfeat_fps,
                  "Frame rate of the videos Py-Feat read (default: derived from its approx_time "
                  "column)")
      ->check(CLI::PositiveNumber);
  return label_point;
}

inline void AddCorpusFlags(CLI::App* cmd, CorpusFlags* f) {
  cmd->add_option("--corpus", f->dir, "Corpus folder (docs/corpus.md)")->required();
  cmd->add_option("--opensmile-mapping", f->options.opensmile_mapping,
                  "openSMILE column mapping: preset 'default' or 'compare', or a JSON file")
      ->capture_default_str();
  cmd->add_option("--exclude", f->options.exclude,
                  "Leave this interaction out (repeatable), e.g. to replay it on a model that "
                  "never saw it");
  f->label_point = AddCorpusReadingFlags(cmd, &f->options);
  cmd->add_option("--threads", f->options.threads, "Threads for loading (0 = all cores)")
      ->capture_default_str();
}

// The corpus side of a protocol: its label point unless --label-point was given.
inline void ApplyProtocolToCorpus(const Protocol& p, CorpusFlags* f) {
  if (f->label_point == nullptr || f->label_point->count() == 0)
    f->options.labels.point = p.label_point;
}

// Loads the corpus with a progress line on stderr.
inline StatusOr<std::vector<InteractionData>> LoadCorpusWithProgress(const CorpusFlags& f) {
  auto ids = ListInteractions(f.dir);
  if (!ids.ok()) return ids.status();
  const int64_t total = f.options.only.empty() ? static_cast<int64_t>(ids->size())
                                               : static_cast<int64_t>(f.options.only.size());
  const int64_t loaded =
      std::max<int64_t>(0, total - static_cast<int64_t>(f.options.exclude.size()));
  Progress progress("load " + f.dir, loaded);
  auto corpus = LoadCorpus(f.dir, f.options, [&](int done, int) { progress.Update(done); });
  progress.Done();
  return corpus;
}

// The model and every training setting as flags. `--protocol` picks the preset every unset flag
// takes its value from (train/eval/include/sedmon/protocol.h); a flag given on the command line
// always wins.
struct ModelFlags {
  std::string kind = "lstm";  // empty: the command has no --model (sweep)
  std::string protocol = "sedmon";
  models::HyperParams hp;
  double validation_fraction = 0.1;
  std::string calibration = "platt";
  int restarts = 0;  // --restarts (Protocol::restarts)
  uint64_t seed = 1;
  std::string lr_c;        // --lr-c as given: a number, "auto", or empty (the preset's)
  bool lr_c_auto = false;  // --lr-c auto (resolved by ResolveModelFlags)
  // One per preset-able flag: copies the preset's value when the flag was not given.
  std::vector<std::function<void(const Protocol&)>> from_preset;
};

namespace internal {

template <typename T>
std::string PresetsHelp(T models::HyperParams::*field) {
  return PresetsHelp([field](const Protocol& p) { return p.hp.*field; });
}

template <typename T>
CLI::Option* PresetOption(CLI::App* cmd, ModelFlags* m, const char* name,
                          T models::HyperParams::*field, const std::string& help) {
  CLI::Option* opt = cmd->add_option(name, m->hp.*field, help + PresetsHelp(field))->group("Model");
  m->from_preset.push_back([opt, m, field](const Protocol& p) {
    if (opt->count() == 0) m->hp.*field = p.hp.*field;
  });
  return opt;
}

inline CLI::Option* PresetFlag(CLI::App* cmd, ModelFlags* m, const char* name,
                               bool models::HyperParams::*field, const std::string& help) {
  CLI::Option* opt = cmd->add_flag(name, m->hp.*field, help + PresetsHelp(field))->group("Model");
  m->from_preset.push_back([opt, m, field](const Protocol& p) {
    if (opt->count() == 0) m->hp.*field = p.hp.*field;
  });
  return opt;
}

}  // namespace internal

inline void AddModelFlags(CLI::App* cmd, ModelFlags* m, bool with_kind = true) {
  using internal::PresetFlag;
  using internal::PresetOption;
  using internal::PresetsHelp;
  if (!with_kind) m->kind.clear();  // the command takes its models its own way (sweep --models)
  if (with_kind) {
    cmd->add_option("--model", m->kind, "Model: lr, dnn, gru, lstm")
        ->check(CLI::IsMember({"lr", "dnn", "gru", "lstm"}))
        ->capture_default_str();
  }
  cmd->add_option("--protocol", m->protocol,
                  "Preset of every training setting below that is not given: paper (the paper's "
                  "text read literally, docs/models.md) or sedmon (our defaults)")
      ->check(CLI::IsMember(ProtocolNames()))
      ->capture_default_str();
  cmd->add_option("--seed", m->seed, "Seed of folds, splits, draws and training")
      ->capture_default_str();
  // Each preset-able flag's help ends with the value under each preset ("[sedmon: 32 | paper:
  // 32]", PresetsHelp): the value taken from --protocol unless the flag is given.
  const std::string d;
  PresetOption(cmd, m, "--hidden1", &models::HyperParams::hidden1, "Units of layer 1" + d);
  PresetOption(cmd, m, "--hidden2", &models::HyperParams::hidden2, "Units of layer 2" + d);
  PresetOption(cmd, m, "--activation", &models::HyperParams::activation,
               "Hidden activation: relu (the paper) or tanh" + d)
      ->check(CLI::IsMember({"relu", "tanh"}));
  PresetOption(cmd, m, "--recurrent-activation", &models::HyperParams::recurrent_activation,
               "GRU/LSTM gates: sigmoid (sedmon) or hard_sigmoid (Keras 2.2, paper)" + d)
      ->check(CLI::IsMember({"sigmoid", "hard_sigmoid"}));
  PresetOption(cmd, m, "--gru-reset-after", &models::HyperParams::gru_reset_after,
               "GRU reset gate after W_hh (true: torch, sedmon) or before (false: Keras 2.2, "
               "paper)" +
                   d);
  PresetOption(cmd, m, "--rnn-bias", &models::HyperParams::rnn_bias,
               "GRU/LSTM biases: double (b_ih and b_hh, torch's, sedmon) or single (b_hh held at "
               "0: Keras 2.2's one bias vector, paper)" +
                   d)
      ->check(CLI::IsMember({"single", "double"}));
  PresetOption(cmd, m, "--head", &models::HyperParams::head,
               "Output: relu2 (softmax over layer 2's ReLUs, sedmon) or dense (a Dense(2) "
               "softmax layer after it, paper)" +
                   d)
      ->check(CLI::IsMember({"relu2", "dense"}));
  PresetOption(cmd, m, "--dropout", &models::HyperParams::dropout, "Dropout probability" + d);
  PresetOption(cmd, m, "--dropout-at", &models::HyperParams::dropout_at,
               "Dropout placement: between (layers 1 and 2), after_each, inputs" + d)
      ->check(CLI::IsMember({"between", "after_each", "inputs"}));
  PresetOption(cmd, m, "--rnn-impl", &models::HyperParams::rnn_impl,
               "GRU/LSTM training implementation: libtorch or fused" + d)
      ->check(CLI::IsMember({"libtorch", "fused"}));
  PresetOption(cmd, m, "--learning-rate", &models::HyperParams::learning_rate,
               "RMSprop learning rate" + d);
  PresetOption(cmd, m, "--rmsprop-alpha", &models::HyperParams::rmsprop_alpha,
               "RMSprop decay (Keras rho)" + d);
  PresetOption(cmd, m, "--batch-size", &models::HyperParams::batch_size, "Mini-batch size" + d);
  PresetOption(cmd, m, "--max-epochs", &models::HyperParams::max_epochs, "Maximum epochs" + d);
  PresetOption(cmd, m, "--patience", &models::HyperParams::patience,
               "Early stopping: epochs without improvement (0: stop at the first)" + d);
  PresetOption(cmd, m, "--restore-best-weights", &models::HyperParams::restore_best_weights,
               "Early stopping: keep the best epoch's weights (true) or the last epoch's "
               "(false, Keras's default)" +
                   d);
  PresetOption(cmd, m, "--tie-rule", &models::HyperParams::tie_rule,
               "A window whose two logits are equal (p(SED) at the threshold): sed (decided SED, "
               "sedmon) or engaged (Keras's argmax, class 0, paper)" +
                   d)
      ->check(CLI::IsMember({"sed", "engaged"}));
  PresetOption(cmd, m, "--early-stop-metric", &models::HyperParams::early_stop_metric,
               "accuracy (the paper), balanced_accuracy or loss" + d)
      ->check(CLI::IsMember({"accuracy", "balanced_accuracy", "loss"}));
  cmd->add_option("--lr-c", m->lr_c,
                  "Logistic regression: inverse L2 strength C, or auto (chosen per training set "
                  "by an inner 3-fold cross-validation by interaction over 1e-6 .. 10)" +
                      PresetsHelp(&models::HyperParams::lr_c))
      ->group("Model");
  PresetOption(cmd, m, "--lr-solver", &models::HyperParams::lr_solver,
               "Logistic regression: lbfgs (intercept not penalised, sedmon) or liblinear (dual "
               "coordinate descent, intercept penalised: scikit-learn 0.20's default, paper)" +
                   d)
      ->check(CLI::IsMember({"lbfgs", "liblinear"}));
  PresetOption(cmd, m, "--lbfgs-max-iter", &models::HyperParams::lbfgs_max_iter,
               "Logistic regression: L-BFGS iterations" + d);
  PresetOption(cmd, m, "--liblinear-max-iter", &models::HyperParams::liblinear_max_iter,
               "Logistic regression: liblinear passes over the data" + d);
  PresetOption(cmd, m, "--liblinear-tol", &models::HyperParams::liblinear_tol,
               "Logistic regression: liblinear's stopping tolerance (scikit-learn tol)" + d);
  internal::PresetFlag(cmd, m, "!--no-class-weights", &models::HyperParams::class_weights,
                       "Do not weight classes by their frequency; class weights");
  PresetOption(cmd, m, "--train-threads", &models::HyperParams::threads,
               "LibTorch threads for training" + d);
  CLI::Option* vf =
      cmd->add_option("--validation-fraction", m->validation_fraction,
                      "Share of the training interactions held out for early stopping" +
                          PresetsHelp([](const Protocol& p) { return p.validation_fraction; }))
          ->group("Model");
  CLI::Option* cal =
      cmd->add_option("--calibration", m->calibration,
                      "p(SED) calibration on the validation split: platt, "
                      "temperature or none" +
                          PresetsHelp([](const Protocol& p) { return p.calibration; }))
          ->check(CLI::IsMember({"platt", "temperature", "none"}));
  CLI::Option* restarts =
      cmd->add_option("--restarts", m->restarts,
                      "Re-initialise a network whose validation windows get one same p(SED) "
                      "(share >= --collapse-share in cv), at most this many times (0: never)" +
                          PresetsHelp([](const Protocol& p) { return p.restarts; }))
          ->check(CLI::NonNegativeNumber)
          ->group("Model");
  m->from_preset.push_back([vf, cal, restarts, m](const Protocol& p) {
    if (vf->count() == 0) m->validation_fraction = p.validation_fraction;
    if (cal->count() == 0) m->calibration = p.calibration;
    if (restarts->count() == 0) m->restarts = p.restarts;
  });
}

// cv and sweep: the cross-validation repeated over seeds, on folds of their own seed.
struct SeedFlags {
  int seeds = 1;
  CLI::Option* fold_seed_option = nullptr;
  uint64_t fold_seed = 1;
  double collapse_share = 0.1;
};
inline void AddSeedFlags(CLI::App* cmd, SeedFlags* s) {
  cmd->add_option("--seeds", s->seeds,
                  "Repeat the whole cross-validation with seeds --seed, --seed + 1, ... (training "
                  "and draws), on the same folds; the report gives every seed and the spread "
                  "between them")
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
  s->fold_seed_option = cmd->add_option("--fold-seed", s->fold_seed,
                                        "Seed of the fold assignment and validation splits "
                                        "(default: --seed, the first seed)");
  cmd->add_option("--collapse-share", s->collapse_share,
                  "A fold is flagged collapsed when this share of its test windows (or more) get "
                  "one same p(SED); --restarts uses it on the validation windows")
      ->check(CLI::Range(1e-9, 1.0))
      ->capture_default_str();
}

// After parsing: every flag not given takes the preset's value. Returns the resolved protocol
// (its name and every setting as used), which reports and model files record.
inline StatusOr<Protocol> ResolveModelFlags(ModelFlags* m) {
  StatusOr<Protocol> preset = ProtocolPreset(m->protocol);
  if (!preset.ok()) return preset.status();
  for (const auto& apply : m->from_preset) apply(*preset);
  m->hp.lr_c = preset->hp.lr_c;
  m->lr_c_auto = m->lr_c == "auto";
  if (!m->lr_c.empty() && !m->lr_c_auto) {
    double c = 0;
    const char* end = m->lr_c.data() + m->lr_c.size();
    const auto parsed = std::from_chars(m->lr_c.data(), end, c);
    if (parsed.ec != std::errc() || parsed.ptr != end || !(c > 0)) {
      return Status::InvalidArgument("--lr-c: expected a number > 0 or 'auto', got '" + m->lr_c +
                                     "'");
    }
    m->hp.lr_c = c;
  }
  if (m->lr_c_auto && !m->kind.empty() && m->kind != "lr")
    return Status::InvalidArgument("--lr-c auto applies to --model lr only, got --model " +
                                   m->kind);
  SED_RETURN_IF_ERROR(m->hp.Validate());
  if (!(m->validation_fraction > 0.0 && m->validation_fraction < 1.0)) {
    return Status::InvalidArgument("--validation-fraction: expected a value in (0, 1), got " +
                                   std::to_string(m->validation_fraction));
  }
  Protocol resolved = *preset;
  resolved.hp = m->hp;
  resolved.validation_fraction = m->validation_fraction;
  resolved.calibration = m->calibration;
  resolved.restarts = m->restarts;
  return resolved;
}

}  // namespace sed::cli
