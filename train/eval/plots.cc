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
constexpr int kFont = cv::FONT_HERSHEY_SIMPLEX;

std::string Fmt(const char* f, double v) {
  char buf[64];
  std::snprintf(buf, sizeof buf, f, v);
  return buf;
}

Status Save(const cv::Mat& img, const std::string& path) {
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

Status PlotRocCurves(const std::vector<NamedCurve>& curves, const std::string& title,
                     const std::string& path) {
  cv::Mat img(560, 680, CV_8UC3, kWhite);
  Axes ax{{70, 50, 440, 440}, 0, 1, 0, 1};
  ax.Draw(img, 5, 5, "%.1f", "%.1f");
  cv::line(img, ax.At(0, 0), ax.At(1, 1), kGrey, 1, cv::LINE_AA);
  Text(img, title, {70, 30}, 0.55, kBlack, 1);
  CentredText(img, "false positive rate", {290, 530});
  Text(img, "TPR", {20, 270});
  for (size_t c = 0; c < curves.size(); ++c) {
    const cv::Scalar& col = kPalette[c % 7];
    std::vector<cv::Point> pts;
    for (const RocPoint& p : curves[c].points) pts.push_back(ax.At(p.fpr, p.tpr));
    cv::polylines(img, pts, false, col, 2, cv::LINE_AA);
    const int y = 80 + static_cast<int>(c) * 22;
    cv::line(img, {520, y - 4}, {540, y - 4}, col, 3);
    Text(img, curves[c].name, {545, y}, 0.4);
    Text(img, "AUC " + Fmt("%.3f", curves[c].auc), {520, y + 12}, 0.35, kDark);
  }
  return Save(img, path);
}

Status PlotReliability(const Reliability& r, const std::string& title, const std::string& path) {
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
  cv::polylines(img, pts, false, kPalette[0], 2, cv::LINE_AA);
  for (const auto& p : pts) cv::circle(img, p, 4, kPalette[0], cv::FILLED, cv::LINE_AA);
  return Save(img, path);
}

Status PlotHeatmap(const std::vector<std::vector<double>>& values,
                   const std::vector<std::string>& row_labels,
                   const std::vector<std::string>& col_labels, const std::string& row_title,
                   const std::string& col_title, const std::string& title,
                   const std::string& path) {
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
  return Save(img, path);
}

Status PlotLines(const std::vector<NamedSeries>& series, const std::vector<std::string>& x_labels,
                 const std::string& x_title, const std::string& y_title, const std::string& title,
                 const std::string& path) {
  cv::Mat img(480, 700, CV_8UC3, kWhite);
  double lo = INFINITY, hi = -INFINITY;
  for (const auto& s : series) {
    for (double v : s.y) {
      if (std::isnan(v)) continue;
      lo = std::min(lo, v);
      hi = std::max(hi, v);
    }
  }
  if (!std::isfinite(lo)) lo = 0, hi = 1;
  const double pad = std::max(0.01, 0.1 * (hi - lo));
  const int n = static_cast<int>(x_labels.size());
  Axes ax{{80, 50, 460, 360}, 0, static_cast<double>(std::max(1, n - 1)), lo - pad, hi + pad};
  ax.Draw(img, 1, 5, "%.0f", "%.3f");
  for (int i = 0; i < n; ++i)
    CentredText(img, x_labels[i], ax.At(i, ax.y0) + cv::Point(0, 30), 0.4);
  Text(img, title, {80, 30}, 0.55);
  CentredText(img, x_title, {310, 460});
  Text(img, y_title, {8, 40}, 0.4);
  for (size_t s = 0; s < series.size(); ++s) {
    const cv::Scalar& col = kPalette[s % 7];
    cv::Point prev(-1, -1);
    for (int i = 0; i < n && i < static_cast<int>(series[s].y.size()); ++i) {
      if (std::isnan(series[s].y[i])) {
        prev = {-1, -1};
        continue;
      }
      const cv::Point p = ax.At(i, series[s].y[i]);
      if (prev.x >= 0) cv::line(img, prev, p, col, 2, cv::LINE_AA);
      cv::circle(img, p, 4, col, cv::FILLED, cv::LINE_AA);
      prev = p;
    }
    const int y = 70 + static_cast<int>(s) * 22;
    cv::line(img, {560, y - 4}, {585, y - 4}, col, 3);
    Text(img, series[s].name, {592, y}, 0.45);
  }
  return Save(img, path);
}

Status PlotTimeline(const std::vector<double>& t, const std::vector<double>& p, double threshold,
                    const std::vector<double>& block_t, const std::vector<int8_t>& a1,
                    const std::vector<int8_t>& a2, const std::string& title,
                    const std::string& path) {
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
  cv::line(img, ax.At(t0, threshold), ax.At(t1, threshold), kPalette[3], 1, cv::LINE_AA);
  cv::Point prev(-1, -1);
  for (size_t i = 0; i < t.size(); ++i) {
    if (std::isnan(p[i])) {
      prev = {-1, -1};
      continue;
    }
    const cv::Point q = ax.At(t[i], p[i]);
    if (prev.x >= 0) cv::line(img, prev, q, kPalette[0], 2, cv::LINE_AA);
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
  Text(img, Fmt("orange line: decision threshold %.2f", threshold), {480, 375}, 0.4, kPalette[3]);
  return Save(img, path);
}

Status WriteCvPlots(const CvResult& result, const std::string& dir) {
  const std::string name = std::string(models::ModelKindName(result.options.kind)) +
                           " tau=" + Fmt("%g", result.options.spec.tau) +
                           " eta=" + Fmt("%g", result.options.spec.eta);
  SED_RETURN_IF_ERROR(
      PlotRocCurves({{name, result.roc, result.auc_mean}}, "ROC, " + name, dir + "/roc.png"));
  return PlotReliability(result.reliability, "Reliability, " + name, dir + "/reliability.png");
}

}  // namespace sed
