#include "sedmon/plots.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "sedmon/atomic_file.h"
#include "sedmon/cv.h"
#include "sedmon/hyper_params.h"

namespace sed {
namespace {

const cv::Scalar kWhite(255, 255, 255), kBlack(0, 0, 0), kGrey(200, 200, 200), kDark(90, 90, 90);
// Colour-blind-safe palette (Okabe-Ito), BGR.
const cv::Scalar kPalette[] = {{178, 114, 0},   {0, 159, 230},  {115, 158, 0}, {0, 94, 213},
                               {167, 121, 204}, {233, 180, 86}, {66, 228, 240}};
// Each name keeps its colour in every picture: a reader compares Figure 4 with a ROC picture by
// colour, so the colour cannot depend on which models a picture happens to show.
struct NamedColour {
  const char* name;
  cv::Scalar bgr;
};
const NamedColour kModelColours[] = {{"lr", kPalette[0]},           {"dnn", kPalette[1]},
                                     {"gru", kPalette[2]},          {"lstm", kPalette[3]},
                                     {"chance", {60, 60, 60}},      {"time", kPalette[4]},
                                     {"best_feature", kPalette[5]}, {"means_lr", {0, 170, 190}}};
const cv::Scalar kOtherModel(130, 130, 130);
constexpr int kFont = cv::FONT_HERSHEY_SIMPLEX;
constexpr int kCaptionHeight = 26;

cv::Scalar ColourOf(const std::string& name) {
  for (const NamedColour& c : kModelColours)
    if (name == c.name) return c.bgr;
  return kOtherModel;
}

std::string Fmt(const char* f, double v) {
  char buf[64];
  std::snprintf(buf, sizeof buf, f, v);
  return buf;
}

// The caption goes on a strip under the picture, so that no picture's layout has to leave room.
Status Save(const cv::Mat& picture, const std::string& path, const std::string& caption = "") {
  cv::Mat img = picture;
  if (!caption.empty()) {
    img = cv::Mat(picture.rows + kCaptionHeight, picture.cols, CV_8UC3, kWhite);
    picture.copyTo(img(cv::Rect(0, 0, picture.cols, picture.rows)));
    cv::line(img, {0, picture.rows}, {picture.cols, picture.rows}, kGrey, 1);
    cv::putText(img, caption, {8, picture.rows + 18}, kFont, 0.45, kDark, 1, cv::LINE_AA);
  }
  std::error_code ec;
  const auto parent = std::filesystem::path(path).parent_path();
  if (!parent.empty()) std::filesystem::create_directories(parent, ec);
  std::vector<uchar> png;
  try {
    if (!cv::imencode(".png", img, png)) return Status::Internal("PNG encoding failed for " + path);
  } catch (const cv::Exception& e) {
    return Status::Internal("PNG encoding failed for " + path + ": " + e.what());
  }
  return WriteFileAtomically(path, [&](std::ostream& out) {
    out.write(reinterpret_cast<const char*>(png.data()), static_cast<std::streamsize>(png.size()));
  });
}

void Text(cv::Mat& img, const std::string& s, cv::Point at, double scale = 0.45,
          const cv::Scalar& colour = kBlack, int thickness = 1) {
  cv::putText(img, s, at, kFont, scale, colour, thickness, cv::LINE_AA);
}

void CentredText(cv::Mat& img, const std::string& s, cv::Point centre, double scale = 0.45,
                 const cv::Scalar& colour = kBlack) {
  int base = 0;
  cv::Size sz = cv::getTextSize(s, kFont, scale, 1, &base);
  Text(img, s, {centre.x - sz.width / 2, centre.y + sz.height / 2}, scale, colour);
}

// A plotting area with axes from (x0, y0) to (x1, y1) in data units.
struct Axes {
  cv::Rect area;
  double x0, x1, y0, y1;
  cv::Point At(double x, double y) const {
    const double fx = (x - x0) / (x1 - x0), fy = (y - y0) / (y1 - y0);
    return {area.x + static_cast<int>(std::lround(fx * area.width)),
            area.y + area.height - static_cast<int>(std::lround(fy * area.height))};
  }
  void Draw(cv::Mat& img, int xticks, int yticks, const char* xfmt, const char* yfmt) const {
    for (int i = 0; i <= yticks; ++i) {
      const double y = y0 + (y1 - y0) * i / yticks;
      cv::line(img, At(x0, y), At(x1, y), kGrey, 1, cv::LINE_AA);
      Text(img, Fmt(yfmt, y), At(x0, y) + cv::Point(-42, 4), 0.4, kDark);
    }
    for (int i = 0; xticks > 0 && i <= xticks; ++i) {
      const double x = x0 + (x1 - x0) * i / xticks;
      cv::line(img, At(x, y0), At(x, y0) + cv::Point(0, 4), kDark, 1);
      CentredText(img, Fmt(xfmt, x), At(x, y0) + cv::Point(0, 16), 0.4, kDark);
    }
    cv::rectangle(img, area, kDark, 1);
  }
  // Time axis with ticks on round values (1, 2 or 5 times a power of ten, about 10 ticks).
  void DrawRoundXTicks(cv::Mat& img) const {
    const double raw = (x1 - x0) / 10;
    if (!(raw > 0)) return;
    const double mag = std::pow(10.0, std::floor(std::log10(raw)));
    const double step = raw / mag < 1.5   ? mag
                        : raw / mag < 3.5 ? 2 * mag
                        : raw / mag < 7.5 ? 5 * mag
                                          : 10 * mag;
    for (double x = std::ceil(x0 / step) * step; x <= x1 + 1e-9; x += step) {
      cv::line(img, At(x, y0), At(x, y0) + cv::Point(0, 4), kDark, 1);
      CentredText(img, Fmt("%.0f", x), At(x, y0) + cv::Point(0, 16), 0.4, kDark);
    }
  }
};

}  // namespace

CaptionFacts CaptionFactsOfCv(const nlohmann::json& report) {
  CaptionFacts f;
  if (report.contains("corpus") && report["corpus"].is_object())
    f.corpora.push_back(report["corpus"]);
  if (report.contains("protocol") && report["protocol"].is_string())
    f.protocols.push_back(report["protocol"].get<std::string>());
  f.seeds_min = f.seeds_max = report.value("seeds_count", 1);
  return f;
}

std::string PlotCaption(const CaptionFacts& f) {
  std::string corpus;
  for (const nlohmann::json& c : f.corpora) {
    const bool synthetic = c.value("synthetic", nlohmann::json(nullptr)) == true;
    const std::string one =
        synthetic ? "synthetic corpus" : "corpus " + c.value("name", std::string("unnamed"));
    if (corpus.find(one) == std::string::npos) corpus += (corpus.empty() ? "" : " + ") + one;
  }
  if (corpus.empty()) corpus = "corpus not recorded";
  std::string protocol;
  for (const std::string& p : f.protocols) protocol += (protocol.empty() ? "" : "/") + p;
  if (protocol.empty()) protocol = "not recorded";
  const std::string seeds =
      f.seeds_min == f.seeds_max
          ? std::to_string(f.seeds_max) + (f.seeds_max == 1 ? " seed" : " seeds")
          : std::to_string(f.seeds_min) + "-" + std::to_string(f.seeds_max) + " seeds";
  return corpus + ", protocol " + protocol + ", " + seeds;
}

std::array<uint8_t, 3> ModelColour(const std::string& name) {
  const cv::Scalar c = ColourOf(name);
  return {static_cast<uint8_t>(c[0]), static_cast<uint8_t>(c[1]), static_cast<uint8_t>(c[2])};
}

std::string MetricDisplayName(const std::string& metric) {
  if (metric == "accuracy") return "balanced accuracy";
  if (metric == "f1") return "macro F1";
  if (metric == "auc") return "AUC";
  return metric;
}

Status PlotRocCurves(const std::vector<NamedCurve>& curves, const std::string& title,
                     const std::string& path, const std::string& caption) {
  cv::Mat img(560, 680, CV_8UC3, kWhite);
  Axes ax{{70, 50, 440, 440}, 0, 1, 0, 1};
  ax.Draw(img, 5, 5, "%.1f", "%.1f");
  cv::line(img, ax.At(0, 0), ax.At(1, 1), kGrey, 1, cv::LINE_AA);
  Text(img, title, {70, 30}, 0.55, kBlack, 1);
  CentredText(img, "false positive rate", {290, 530});
  Text(img, "TPR", {20, 270});
  for (size_t c = 0; c < curves.size(); ++c) {
    const cv::Scalar col = ColourOf(curves[c].name);
    std::vector<cv::Point> pts;
    for (const RocPoint& p : curves[c].points) pts.push_back(ax.At(p.fpr, p.tpr));
    cv::polylines(img, pts, false, col, 2, cv::LINE_AA);
    const int y = 80 + static_cast<int>(c) * 22;
    cv::line(img, {520, y - 4}, {540, y - 4}, col, 3);
    Text(img, curves[c].name, {545, y}, 0.4);
    Text(img, "AUC " + Fmt("%.3f", curves[c].auc), {520, y + 12}, 0.35, kDark);
  }
  return Save(img, path, caption);
}

Status PlotReliability(const Reliability& r, const std::string& title, const std::string& path,
                       const std::string& caption, const std::string& model) {
  const cv::Scalar col = model.empty() ? kPalette[0] : ColourOf(model);
  cv::Mat img(560, 560, CV_8UC3, kWhite);
  Axes ax{{70, 50, 440, 440}, 0, 1, 0, 1};
  ax.Draw(img, 5, 5, "%.1f", "%.1f");
  cv::line(img, ax.At(0, 0), ax.At(1, 1), kGrey, 1, cv::LINE_AA);
  Text(img, title + "  (ECE " + Fmt("%.3f", r.ece) + ")", {70, 30}, 0.5);
  CentredText(img, "predicted p(SED)", {290, 530});
  Text(img, "observed", {4, 270}, 0.4);
  int64_t max_count = 1;
  for (const auto& b : r.bins) max_count = std::max(max_count, b.count);
  std::vector<cv::Point> pts;
  for (const auto& b : r.bins) {
    // Grey bar: share of predictions in the bin (scaled to the axis), for how much each point
    // weighs.
    const double h = 0.25 * static_cast<double>(b.count) / max_count;
    cv::rectangle(img, ax.At(b.lo, 0), ax.At(b.hi, h), cv::Scalar(225, 225, 225), cv::FILLED);
    if (b.count == 0) continue;
    pts.push_back(ax.At(b.mean_p, b.frac_positive));
  }
  cv::polylines(img, pts, false, col, 2, cv::LINE_AA);
  for (const auto& p : pts) cv::circle(img, p, 4, col, cv::FILLED, cv::LINE_AA);
  return Save(img, path, caption);
}

Status PlotHeatmap(const std::vector<std::vector<double>>& values,
                   const std::vector<std::string>& row_labels,
                   const std::vector<std::string>& col_labels, const std::string& row_title,
                   const std::string& col_title, const std::string& title, const std::string& path,
                   const std::string& caption) {
  const int rows = static_cast<int>(values.size());
  const int cols = rows ? static_cast<int>(values[0].size()) : 0;
  const int cell = 64, left = 90, top = 80;
  cv::Mat img(top + rows * cell + 60, std::max(left + cols * cell + 40, 640), CV_8UC3, kWhite);
  double lo = INFINITY, hi = -INFINITY;
  for (const auto& row : values) {
    for (double v : row) {
      if (std::isnan(v)) continue;
      lo = std::min(lo, v);
      hi = std::max(hi, v);
    }
  }
  if (!(hi > lo)) hi = lo + 1e-9;
  Text(img, title, {left, 30}, 0.55);
  CentredText(img, col_title, {left + cols * cell / 2, 55});
  Text(img, row_title, {8, top - 10}, 0.45);
  for (int r = 0; r < rows; ++r) {
    CentredText(img, row_labels[r], {left - 25, top + r * cell + cell / 2});
    for (int c = 0; c < cols; ++c) {
      if (r == 0) CentredText(img, col_labels[c], {left + c * cell + cell / 2, top - 10});
      const cv::Rect rect(left + c * cell, top + r * cell, cell - 2, cell - 2);
      const double v = values[r][c];
      if (std::isnan(v)) {
        cv::rectangle(img, rect, cv::Scalar(245, 245, 245), cv::FILLED);
        continue;
      }
      // Viridis-like ramp from dark blue (low) to yellow (high).
      const double f = (v - lo) / (hi - lo);
      cv::Mat one(1, 1, CV_8UC1, cv::Scalar(static_cast<int>(f * 255)));
      cv::Mat coloured;
      cv::applyColorMap(one, coloured, cv::COLORMAP_VIRIDIS);
      const cv::Vec3b bgr = coloured.at<cv::Vec3b>(0, 0);
      cv::rectangle(img, rect, cv::Scalar(bgr[0], bgr[1], bgr[2]), cv::FILLED);
      CentredText(img, Fmt(v < 1.5 ? "%.3f" : "%.1f", v), {rect.x + cell / 2, rect.y + cell / 2},
                  0.42, f > 0.6 ? kBlack : kWhite);
    }
  }
  Text(img, "range " + Fmt("%.3f", lo) + " .. " + Fmt("%.3f", hi), {left, top + rows * cell + 30},
       0.4, kDark);
  return Save(img, path, caption);
}

namespace {
constexpr int kLinesYTicks = 5;
double At(const std::vector<double>& v, size_t i) { return i < v.size() ? v[i] : std::nan(""); }
}  // namespace

LinesTicks LinesTickLabels(const std::vector<NamedSeries>& series,
                           const std::vector<std::string>& x_labels) {
  double lo = INFINITY, hi = -INFINITY;
  for (const auto& s : series) {
    for (size_t i = 0; i < s.y.size() && i < x_labels.size(); ++i) {
      if (std::isnan(s.y[i])) continue;
      // The bars must fit: the widest of the two spreads on either side.
      double bar = 0;
      for (double sd : {At(s.fold_sd, i), At(s.seed_sd, i)})
        if (std::isfinite(sd)) bar = std::max(bar, sd);
      lo = std::min(lo, s.y[i] - bar);
      hi = std::max(hi, s.y[i] + bar);
    }
  }
  if (!std::isfinite(lo)) lo = 0, hi = 1;
  const double pad = std::max(0.01, 0.1 * (hi - lo));
  LinesTicks t;
  t.y_lo = lo - pad;
  t.y_hi = hi + pad;
  // The x axis is categorical: each label once, under its own tick (no numeric ticks beside them,
  // which printed the first and last index a second time).
  t.x = x_labels;
  // As many decimals as it takes for neighbouring ticks to read differently.
  for (int decimals = 2; decimals <= 6; ++decimals) {
    t.y.clear();
    const std::string fmt = "%." + std::to_string(decimals) + "f";
    for (int i = 0; i <= kLinesYTicks; ++i)
      t.y.push_back(Fmt(fmt.c_str(), t.y_lo + (t.y_hi - t.y_lo) * i / kLinesYTicks));
    bool distinct = true;
    for (size_t i = 1; i < t.y.size(); ++i) distinct = distinct && t.y[i] != t.y[i - 1];
    if (distinct) break;
  }
  return t;
}

Status PlotLines(const std::vector<NamedSeries>& series, const std::vector<std::string>& x_labels,
                 const std::string& x_title, const std::string& y_title, const std::string& title,
                 const std::string& path, const std::string& caption) {
  cv::Mat img(500, 720, CV_8UC3, kWhite);
  const LinesTicks ticks = LinesTickLabels(series, x_labels);
  const int n = static_cast<int>(x_labels.size());
  // Half a category of margin on both sides, so that the bars at the ends are not on the frame.
  Axes ax{{80, 50, 460, 360}, -0.5, n - 0.5, ticks.y_lo, ticks.y_hi};
  for (int i = 0; i <= kLinesYTicks; ++i) {
    const double y = ticks.y_lo + (ticks.y_hi - ticks.y_lo) * i / kLinesYTicks;
    cv::line(img, ax.At(ax.x0, y), ax.At(ax.x1, y), kGrey, 1, cv::LINE_AA);
    Text(img, ticks.y[i], ax.At(ax.x0, y) + cv::Point(-58, 4), 0.4, kDark);
  }
  cv::rectangle(img, ax.area, kDark, 1);
  for (int i = 0; i < n; ++i) {
    cv::line(img, ax.At(i, ax.y0), ax.At(i, ax.y0) + cv::Point(0, 4), kDark, 1);
    CentredText(img, ticks.x[i], ax.At(i, ax.y0) + cv::Point(0, 18), 0.4, kDark);
  }
  Text(img, title, {80, 30}, 0.55);
  CentredText(img, x_title, {310, 450});
  Text(img, y_title, {8, 42}, 0.4);
  bool fold_bars = false, seed_bars = false;
  const int shift = series.size() > 1 ? 6 : 0;  // side by side, so that bars do not cover others
  for (size_t s = 0; s < series.size(); ++s) {
    const cv::Scalar col = ColourOf(series[s].name);
    const int dx = static_cast<int>(s) * shift - static_cast<int>(series.size() - 1) * shift / 2;
    cv::Point prev(-1, -1);
    for (int i = 0; i < n && i < static_cast<int>(series[s].y.size()); ++i) {
      const double y = series[s].y[i];
      if (std::isnan(y)) {
        prev = {-1, -1};
        continue;
      }
      const cv::Point p = ax.At(i, y) + cv::Point(dx, 0);
      // Fold sd: a thin bar with caps; sd between seeds: a thick bar without caps beside it.
      const double fsd = At(series[s].fold_sd, i), ssd = At(series[s].seed_sd, i);
      if (std::isfinite(fsd) && fsd > 0) {
        const cv::Point a = ax.At(i, y - fsd) + cv::Point(dx, 0);
        const cv::Point b = ax.At(i, y + fsd) + cv::Point(dx, 0);
        cv::line(img, a, b, col, 1, cv::LINE_AA);
        cv::line(img, a - cv::Point(4, 0), a + cv::Point(4, 0), col, 1, cv::LINE_AA);
        cv::line(img, b - cv::Point(4, 0), b + cv::Point(4, 0), col, 1, cv::LINE_AA);
        fold_bars = true;
      }
      if (std::isfinite(ssd) && ssd > 0) {
        const cv::Point a = ax.At(i, y - ssd) + cv::Point(dx + 3, 0);
        const cv::Point b = ax.At(i, y + ssd) + cv::Point(dx + 3, 0);
        cv::line(img, a, b, col, 4, cv::LINE_8);
        seed_bars = true;
      }
      if (prev.x >= 0) cv::line(img, prev, p, col, 2, cv::LINE_AA);
      cv::circle(img, p, 4, col, cv::FILLED, cv::LINE_AA);
      prev = p;
    }
    const int y = 70 + static_cast<int>(s) * 22;
    cv::line(img, {570, y - 4}, {595, y - 4}, col, 3);
    Text(img, series[s].name, {602, y}, 0.45);
  }
  // The legend of the bars, only for the bars drawn.
  int ly = 70 + static_cast<int>(series.size()) * 22 + 16;
  if (fold_bars) {
    cv::line(img, {582, ly - 14}, {582, ly + 2}, kDark, 1);
    cv::line(img, {578, ly - 14}, {586, ly - 14}, kDark, 1);
    cv::line(img, {578, ly + 2}, {586, ly + 2}, kDark, 1);
    Text(img, "+-1 sd over", {594, ly - 6}, 0.38);
    Text(img, "folds", {594, ly + 8}, 0.38);
    ly += 34;
  }
  if (seed_bars) {
    cv::line(img, {582, ly - 14}, {582, ly + 2}, kDark, 4, cv::LINE_8);
    Text(img, "+-1 sd between", {594, ly - 6}, 0.38);
    Text(img, "seeds", {594, ly + 8}, 0.38);
  }
  return Save(img, path, caption);
}

Status PlotTimeline(const std::vector<double>& t, const std::vector<double>& p, double threshold,
                    const std::vector<double>& block_t, const std::vector<int8_t>& a1,
                    const std::vector<int8_t>& a2, const std::string& title,
                    const std::string& path, const std::string& model) {
  double t0 = INFINITY, t1 = -INFINITY;
  for (double x : t) t0 = std::min(t0, x), t1 = std::max(t1, x);
  for (double x : block_t) t0 = std::min(t0, x), t1 = std::max(t1, x + 0.5);
  if (!std::isfinite(t0))
    return Status::InvalidArgument("timeline of " + path + ": nothing to draw");
  const int width = 1200;
  cv::Mat img(420, width, CV_8UC3, kWhite);
  Axes ax{{90, 50, width - 120, 220}, t0, t1, 0, 1};
  ax.Draw(img, 0, 4, "%.0f", "%.2f");
  ax.DrawRoundXTicks(img);
  Text(img, title, {90, 30}, 0.55);
  CentredText(img, "time (s)", {width / 2, 410});
  Text(img, "p(SED)", {8, 150}, 0.45);
  // The threshold in black: the model colours are the models'.
  cv::line(img, ax.At(t0, threshold), ax.At(t1, threshold), kBlack, 1, cv::LINE_AA);
  const cv::Scalar p_colour = model.empty() ? kPalette[0] : ColourOf(model);
  cv::Point prev(-1, -1);
  for (size_t i = 0; i < t.size(); ++i) {
    if (std::isnan(p[i])) {
      prev = {-1, -1};
      continue;
    }
    const cv::Point q = ax.At(t[i], p[i]);
    if (prev.x >= 0) cv::line(img, prev, q, p_colour, 2, cv::LINE_AA);
    prev = q;
  }
  // Annotation bands: SED red, engaged light green, not usable grey.
  auto band = [&](const std::vector<int8_t>& a, int y, const char* name) {
    Text(img, name, {8, y + 14}, 0.4);
    for (size_t k = 0; k < block_t.size() && k < a.size(); ++k) {
      const cv::Scalar col = a[k] < 0 ? cv::Scalar(225, 225, 225)
                             : a[k]   ? cv::Scalar(60, 60, 220)
                                      : cv::Scalar(190, 235, 190);
      const int x0 = ax.At(block_t[k], 0).x, x1 = ax.At(block_t[k] + 0.5, 0).x;
      cv::rectangle(img, {x0, y}, {std::max(x0 + 1, x1), y + 20}, col, cv::FILLED);
    }
  };
  band(a1, 300, "annotator 1");
  band(a2, 330, "annotator 2");
  Text(img, "red: SED   green: engaged   grey: not usable", {90, 375}, 0.4, kDark);
  Text(img, Fmt("black line: decision threshold %.2f", threshold), {480, 375}, 0.4, kBlack);
  return Save(img, path);
}

Status WriteCvPlots(const CvResult& result, const std::string& dir, const std::string& caption) {
  const std::string model = models::ModelKindName(result.options.kind);
  const std::string name = model + " tau=" + Fmt("%g", result.options.spec.tau) +
                           " eta=" + Fmt("%g", result.options.spec.eta);
  SED_RETURN_IF_ERROR(PlotRocCurves({{model, result.roc, result.auc_mean}}, "ROC, " + name,
                                    dir + "/roc.png", caption));
  return PlotReliability(result.reliability, "Reliability, " + name, dir + "/reliability.png",
                         caption, model);
}

}  // namespace sed
