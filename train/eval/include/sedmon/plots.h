#pragma once
// PNG pictures drawn with OpenCV, for what a person would rather look at than read: ROC curves, the
// tau x eta heat map of the paper's Table 2, the metrics across eta (the paper's Figure 4), a
// reliability diagram, and a timeline of p(SED) against both annotators for one interaction.
// Every function writes the file atomically and returns an error naming the path on failure.
// Thread-safety: pure functions.

#include <string>
#include <utility>
#include <vector>

#include "sedmon/metrics.h"
#include "sedmon/status.h"

namespace sed {

struct CvResult;

struct NamedCurve {
  std::string name;
  std::vector<RocPoint> points;
  double auc;
};
Status PlotRocCurves(const std::vector<NamedCurve>& curves, const std::string& title,
                     const std::string& path);

Status PlotReliability(const Reliability& r, const std::string& title, const std::string& path);

// values[row][col], NaN where there is no cell; shows each value in its cell.
Status PlotHeatmap(const std::vector<std::vector<double>>& values,
                   const std::vector<std::string>& row_labels,
                   const std::vector<std::string>& col_labels, const std::string& row_title,
                   const std::string& col_title, const std::string& title, const std::string& path);

struct NamedSeries {
  std::string name;
  std::vector<double> y;  // one per x label; NaN = gap
};
Status PlotLines(const std::vector<NamedSeries>& series, const std::vector<std::string>& x_labels,
                 const std::string& x_title, const std::string& y_title, const std::string& title,
                 const std::string& path);

// t: seconds; p: p(SED) of the window ending at t (NaN = none); a1 / a2: the annotators' labels of
// the blocks starting at block_t (-1 = not usable).
Status PlotTimeline(const std::vector<double>& t, const std::vector<double>& p, double threshold,
                    const std::vector<double>& block_t, const std::vector<int8_t>& a1,
                    const std::vector<int8_t>& a2, const std::string& title,
                    const std::string& path);

// roc.png and reliability.png of a cross-validation into `dir` (created if needed).
Status WriteCvPlots(const CvResult& result, const std::string& dir);

}  // namespace sed
