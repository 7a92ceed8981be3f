#pragma once
// PNG pictures drawn with OpenCV, for what a person would rather look at than read: ROC curves, the
// tau x eta heat map of the paper's Table 2, the metrics across eta (the paper's Figure 4), a
// reliability diagram, and a timeline of p(SED) against both annotators for one interaction.
// Every function writes the file atomically and returns an error naming the path on failure.
// A picture of results carries a caption on the image (which corpus, protocol, how many seeds:
// PlotCaption), so that a picture shown alone still says what it is; each model keeps one colour
// in every picture (ModelColour), whatever subset a picture shows.
// Thread-safety: pure functions.

#include <array>
#include <cstdint>
#include <nlohmann/json.hpp>
#include <string>
#include <utility>
#include <vector>

#include "sedmon/metrics.h"
#include "sedmon/status.h"

namespace sed {

struct CvResult;

// What a caption says, gathered from the JSON a picture is drawn from.
struct CaptionFacts {
  // One corpus provenance object per distinct corpus (sedmon/corpus_provenance.h: name,
  // synthetic); empty when no report recorded one.
  std::vector<nlohmann::json> corpora;
  std::vector<std::string> protocols;  // distinct, in order of first appearance
  int seeds_min = 1, seeds_max = 1;
};
// From a cv JSON report (CvResultToJson with its "corpus" object).
CaptionFacts CaptionFactsOfCv(const nlohmann::json& report);
// "synthetic corpus, protocol paper, 5 seeds"; "corpus ue-hri, protocol sedmon, 1 seed"; a corpus
// nothing recorded is "corpus not recorded", several corpora or protocols are all named.
std::string PlotCaption(const CaptionFacts& facts);

// BGR of a model's (lr, dnn, gru, lstm) or a baseline's (chance, time, best_feature, means_lr)
// lines: fixed per name, dark grey for any other name.
std::array<uint8_t, 3> ModelColour(const std::string& name);

// The name of a metric key of the JSON reports on an axis or a title: "accuracy" is the accuracy on
// class-balanced test sets (metrics.h BalancedEvaluation), i.e. the balanced accuracy; "f1" the
// macro F1.
std::string MetricDisplayName(const std::string& metric);

struct NamedCurve {
  std::string name;
  std::vector<RocPoint> points;
  double auc;
};
// `caption`, when not empty, is printed under the picture (PlotCaption).
Status PlotRocCurves(const std::vector<NamedCurve>& curves, const std::string& title,
                     const std::string& path, const std::string& caption = "");

Status PlotReliability(const Reliability& r, const std::string& title, const std::string& path,
                       const std::string& caption = "", const std::string& model = "");

// values[row][col], NaN where there is no cell; shows each value in its cell.
Status PlotHeatmap(const std::vector<std::vector<double>>& values,
                   const std::vector<std::string>& row_labels,
                   const std::vector<std::string>& col_labels, const std::string& row_title,
                   const std::string& col_title, const std::string& title, const std::string& path,
                   const std::string& caption = "");

struct NamedSeries {
  std::string name;       // also the colour (ModelColour)
  std::vector<double> y;  // one per x label; NaN = gap
  // Error bars, one per x label (or empty); NaN = none at that point. fold_sd: the sd over the
  // folds (with several seeds, its mean over the seeds); seed_sd: the sd between the seeds' means.
  std::vector<double> fold_sd, seed_sd;
};
// The texts PlotLines prints on its axes: every x label once under its tick, the y ticks' values.
struct LinesTicks {
  std::vector<std::string> x, y;
  double y_lo = 0, y_hi = 1;
};
LinesTicks LinesTickLabels(const std::vector<NamedSeries>& series,
                           const std::vector<std::string>& x_labels);
// Lines across categorical x labels with their error bars (a legend says which bar is which when
// any is drawn).
Status PlotLines(const std::vector<NamedSeries>& series, const std::vector<std::string>& x_labels,
                 const std::string& x_title, const std::string& y_title, const std::string& title,
                 const std::string& path, const std::string& caption = "");

// t: seconds; p: p(SED) of the window ending at t (NaN = none); a1 / a2: the annotators' labels of
// the blocks starting at block_t (-1 = not usable); `model` (lr, dnn, gru, lstm) colours p.
Status PlotTimeline(const std::vector<double>& t, const std::vector<double>& p, double threshold,
                    const std::vector<double>& block_t, const std::vector<int8_t>& a1,
                    const std::vector<int8_t>& a2, const std::string& title,
                    const std::string& path, const std::string& model = "");

// roc.png and reliability.png of a cross-validation into `dir` (created if needed), with `caption`.
Status WriteCvPlots(const CvResult& result, const std::string& dir,
                    const std::string& caption = "");

}  // namespace sed
