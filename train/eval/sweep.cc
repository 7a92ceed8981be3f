#include "sedmon/sweep.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iomanip>
#include <map>
#include <sstream>

#include "sedmon/atomic_file.h"
#include "sedmon/plots.h"
#include "sedmon/run_info.h"
#include "sedmon/stream_csv.h"

namespace sed {
namespace fs = std::filesystem;
namespace {

std::string Num(double x) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%g", x);
  return buf;
}

bool Close(double a, double b) { return std::fabs(a - b) < 1e-9; }

const SweepCell* Find(const std::vector<SweepCell>& cells, const std::string& model, double tau,
                      double eta) {
  for (const SweepCell& c : cells) {
    if (c.model == model && Close(c.tau, tau) && Close(c.eta, eta)) return &c;
  }
  return nullptr;
}

double Metric(const SweepCell* c, const std::string& metric) {
  if (c == nullptr) return std::nan("");
  return c->result.at(metric).at("mean").get<double>();
}

// The sd between the cell's seeds' means; NaN for a cell of one seed (or one from before seeds).
double SeedSd(const SweepCell* c, const std::string& metric) {
  if (c == nullptr || c->result.value("seeds_count", 1) < 2) return std::nan("");
  return c->result.at(metric).value("seed_sd", std::nan(""));
}

int MaxSeeds(const std::vector<SweepCell>& cells) {
  int n = 1;
  for (const SweepCell& c : cells) n = std::max(n, c.result.value("seeds_count", 1));
  return n;
}

// At most ~200 points of a ROC curve, keeping both ends.
nlohmann::json Downsample(const std::vector<RocPoint>& roc) {
  nlohmann::json out = nlohmann::json::array();
  const size_t step = std::max<size_t>(1, roc.size() / 200);
  for (size_t i = 0; i < roc.size(); i += step) out.push_back({roc[i].fpr, roc[i].tpr});
  if (!roc.empty()) out.push_back({roc.back().fpr, roc.back().tpr});
  return out;
}

}  // namespace

StatusOr<std::vector<double>> ParseRange(const std::string& text, const char* flag) {
  std::vector<double> out;
  auto bad = [&] {
    return Status::InvalidArgument(
        std::string(flag) + " '" + text +
        "': expected a value (5), a list (1,2,5) or a range (0-6, 0-3:0.5)");
  };
  try {
    if (text.find(',') != std::string::npos) {
      std::stringstream ss(text);
      std::string item;
      while (std::getline(ss, item, ',')) out.push_back(std::stod(item));
    } else if (auto dash = text.find('-'); dash != std::string::npos && dash > 0) {
      double step = 1.0;
      std::string hi_text = text.substr(dash + 1);
      if (auto colon = hi_text.find(':'); colon != std::string::npos) {
        step = std::stod(hi_text.substr(colon + 1));
        hi_text = hi_text.substr(0, colon);
      }
      const double lo = std::stod(text.substr(0, dash)), hi = std::stod(hi_text);
      if (!(step > 0) || hi < lo) return bad();
      for (int k = 0; lo + k * step <= hi + 1e-9; ++k) out.push_back(lo + k * step);
    } else {
      out.push_back(std::stod(text));
    }
  } catch (const std::exception&) {
    return bad();
  }
  if (out.empty()) return bad();
  return out;
}

nlohmann::json CellSettings(const CvOptions& o, const std::string& fingerprint) {
  nlohmann::json j = {{"model", models::ModelKindName(o.kind)},
                      {"tau", o.spec.tau},
                      {"eta", o.spec.eta},
                      {"folds", o.folds},
                      {"seed", o.seed},
                      {"draws", o.balanced_draws},
                      {"protocol", o.protocol},
                      {"validation_fraction", o.validation_fraction},
                      {"calibration", o.calibration},
                      {"hyper_parameters", o.hp.ToJson()},
                      {"data", CorpusReadingJson(o.reading)},
                      {"corpus_fingerprint", fingerprint}};
  // Only when they differ from what a cell was before these settings existed, so that a state
  // folder of one-seed cells stays reusable.
  if (o.seeds != 1) j["seeds"] = o.seeds;
  if (o.FoldSeed() != o.seed) j["fold_seed"] = o.FoldSeed();
  if (o.restarts != 0) j["restarts"] = o.restarts;
  if (o.collapse_share != 0.1) j["collapse_share"] = o.collapse_share;
  return j;
}

std::string CellFileName(const std::string& model, double tau, double eta) {
  return "cell_" + model + "_tau" + Num(tau) + "_eta" + Num(eta) + ".json";
}

namespace {
// Whether logistic regression's solver reached its tolerance in every fold of every seed, and
// where it stopped when not; null for the networks, which are trained by epochs. A cell keeps
// this so that a sweep's tables can say it (the cv report's per-fold histories are not kept).
// The count is the report's own `lr_converged_folds`.
nlohmann::json SolverJson(const CvResult& r, const nlohmann::json& report) {
  if (r.options.kind != models::ModelKind::kLogReg) return nullptr;
  nlohmann::json folds = nlohmann::json::array();
  for (const FoldResult& f : r.folds) {
    nlohmann::json fold = {{"seed", f.seed},
                           {"fold", f.fold + 1},
                           {"iterations", f.history.value("iterations", 0)},
                           {"converged", f.history.value("converged", false)},
                           {"tolerance", f.history.value("tolerance", 0.0)}};
    for (const char* key : {"dual_max_violation", "grad_max_abs"})
      if (f.history.contains(key)) fold[key] = f.history[key];
    folds.push_back(fold);
  }
  return {{"name", r.folds.empty() ? "" : r.folds[0].history.value("solver", "")},
          {"converged_folds", report["lr_converged_folds"]},
          {"folds", folds}};
}

// A cell's solver record, or null for a cell written before cells kept one (and for networks).
const nlohmann::json* SolverRecord(const SweepCell& c) {
  auto it = c.result.find("solver");
  return it == c.result.end() || it->is_null() ? nullptr : &*it;
}
}  // namespace

StatusOr<SweepCell> RunOrLoadCell(const std::vector<InteractionData>& corpus,
                                  const std::string& fingerprint, const CvOptions& options,
                                  const std::string& state_dir, bool* reused,
                                  const CvProgressFn& progress,
                                  const nlohmann::json& corpus_provenance) {
  const std::string model = models::ModelKindName(options.kind);
  const std::string path =
      (fs::path(state_dir) / CellFileName(model, options.spec.tau, options.spec.eta)).string();
  const nlohmann::json settings = CellSettings(options, fingerprint);
  *reused = false;
  std::error_code ec;
  if (fs::exists(path, ec)) {
    auto text = ReadWholeFile(path);
    if (text.ok()) {
      nlohmann::json j = nlohmann::json::parse(*text, nullptr, false);
      if (!j.is_discarded() && j.contains("settings") && j["settings"] == settings) {
        *reused = true;
        return SweepCell{model, options.spec.tau, options.spec.eta, j};
      }
    }
    // A cell computed with other settings (or damaged) is recomputed, never mixed in.
  }
  fs::create_directories(state_dir, ec);
  if (ec)
    return Status::IoError("cannot create sweep state folder " + state_dir + ": " + ec.message());
  const RunStart started = RunStart::Now();
  auto r = RunCrossValidation(corpus, options, progress);
  if (!r.ok()) {
    return r.status().WithContext(model + " tau=" + Num(options.spec.tau) +
                                  " eta=" + Num(options.spec.eta));
  }
  nlohmann::json full = CvResultToJson(*r, corpus);
  nlohmann::json j = {{"settings", settings},
                      {"solver", SolverJson(*r, full)},
                      {"corpus", corpus_provenance},
                      {"run", RunJson(started, options.hp.threads)},
                      {"accuracy", full["accuracy"]},
                      {"f1", full["f1"]},
                      {"auc", full["auc"]},
                      {"ece", full["ece"]},
                      {"calibration_failed_folds", full["calibration_failed_folds"]},
                      {"confusion", full["confusion"]},
                      {"seeds_count", full["seeds_count"]},
                      {"seeds", full["seeds"]},
                      {"between_seeds", full["between_seeds"]},
                      {"collapse", full["collapse"]},
                      {"roc", Downsample(r->roc)},
                      {"windows",
                       [&] {
                         int64_t n = 0;
                         for (const auto& f : r->folds) n += f.test_windows;
                         return n;
                       }()},
                      {"seconds", [&] {
                         double s = 0;
                         for (const auto& f : r->folds) s += f.seconds;
                         return s;
                       }()}};
  SED_RETURN_IF_ERROR(
      WriteFileAtomically(path, [&](std::ostream& out) { out << j.dump(1) << "\n"; }));
  return SweepCell{model, options.spec.tau, options.spec.eta, j};
}

StatusOr<std::vector<SweepCell>> LoadCells(const std::string& state_dir) {
  std::error_code ec;
  if (!fs::is_directory(state_dir, ec))
    return Status::NotFound("no sweep state folder " + state_dir);
  std::vector<std::string> files;
  for (const auto& e : fs::directory_iterator(state_dir, ec)) {
    const std::string name = e.path().filename().string();
    if (name.rfind("cell_", 0) == 0 && e.path().extension() == ".json")
      files.push_back(e.path().string());
  }
  std::sort(files.begin(), files.end());
  std::vector<SweepCell> cells;
  for (const std::string& f : files) {
    SED_ASSIGN_OR_RETURN(std::string text, ReadWholeFile(f));
    nlohmann::json j = nlohmann::json::parse(text, nullptr, false);
    if (j.is_discarded() || !j.contains("settings")) {
      return Status::InvalidArgument(f + ": not a sweep cell file (no settings)");
    }
    const auto& s = j["settings"];
    cells.push_back({s.at("model").get<std::string>(), s.at("tau").get<double>(),
                     s.at("eta").get<double>(), j});
  }
  return cells;
}

std::vector<SweepCellKey> SweepTables::Cells() const {
  std::vector<SweepCellKey> out;
  for (const std::string& m : models) {
    for (double tau : taus) {
      for (double eta : etas) {
        if (eta <= tau + 1e-9) out.push_back({m, tau, eta});
      }
    }
  }
  return out;
}

std::vector<SweepCell> SweepTables::Select(const std::vector<SweepCell>& cells) const {
  std::vector<SweepCell> out;
  for (const SweepCell& c : cells) {
    for (const SweepCellKey& k : Cells()) {
      if (k.model == c.model && Close(k.tau, c.tau) && Close(k.eta, c.eta)) {
        out.push_back(c);
        break;
      }
    }
  }
  return out;
}

CaptionFacts SweepCaptionFacts(const std::vector<SweepCell>& cells) {
  CaptionFacts f;
  bool first = true;
  for (const SweepCell& c : cells) {
    const nlohmann::json& corpus = c.result.value("corpus", nlohmann::json(nullptr));
    // Corpora told apart by name and kind (the fingerprint is in each cell's settings).
    if (corpus.is_object()) {
      bool seen = false;
      for (const nlohmann::json& k : f.corpora)
        seen = seen || (k.value("name", "") == corpus.value("name", "") &&
                        k.value("synthetic", nlohmann::json(nullptr)) ==
                            corpus.value("synthetic", nlohmann::json(nullptr)));
      if (!seen) f.corpora.push_back(corpus);
    }
    const std::string protocol = c.result["settings"].value("protocol", "");
    if (!protocol.empty() &&
        std::find(f.protocols.begin(), f.protocols.end(), protocol) == f.protocols.end())
      f.protocols.push_back(protocol);
    const int seeds = c.result.value("seeds_count", 1);
    f.seeds_min = first ? seeds : std::min(f.seeds_min, seeds);
    f.seeds_max = first ? seeds : std::max(f.seeds_max, seeds);
    first = false;
  }
  return f;
}

nlohmann::json SweepTables::ToJson(const std::vector<SweepCell>& all_cells) const {
  const std::vector<SweepCell> cells = Select(all_cells);
  nlohmann::json out = {{"taus", taus}, {"etas", etas}, {"models", nlohmann::json::object()}};
  for (const std::string& m : models) {
    nlohmann::json tables = nlohmann::json::object();
    for (const char* metric : {"accuracy", "f1", "auc"}) {
      nlohmann::json rows = nlohmann::json::array();
      for (double tau : taus) {
        nlohmann::json row = nlohmann::json::array();
        for (double eta : etas) {
          const SweepCell* c = eta <= tau + 1e-9 ? Find(cells, m, tau, eta) : nullptr;
          row.push_back(c ? nlohmann::json(Metric(c, metric)) : nlohmann::json(nullptr));
        }
        rows.push_back(row);
      }
      tables[metric] = rows;
    }
    out["models"][m] = tables;
    // The sd between seeds of every cell run with several (null elsewhere), same layout.
    nlohmann::json sds = nlohmann::json::object();
    for (const char* metric : {"accuracy", "f1", "auc"}) {
      nlohmann::json rows = nlohmann::json::array();
      for (double tau : taus) {
        nlohmann::json row = nlohmann::json::array();
        for (double eta : etas) {
          const double sd =
              eta <= tau + 1e-9 ? SeedSd(Find(cells, m, tau, eta), metric) : std::nan("");
          row.push_back(std::isnan(sd) ? nlohmann::json(nullptr) : nlohmann::json(sd));
        }
        rows.push_back(row);
      }
      sds[metric] = rows;
    }
    out["seed_sd"][m] = sds;
  }
  const CaptionFacts facts = SweepCaptionFacts(cells);
  out["seeds_min"] = facts.seeds_min;
  out["seeds_max"] = MaxSeeds(cells);
  out["corpora"] = facts.corpora;
  out["protocols"] = facts.protocols;
  out["caption"] = PlotCaption(facts);
  // The commits the cells were computed at (a merge of cells from several builds says so).
  std::vector<std::string> commits;
  for (const SweepCell& c : cells) {
    const std::string commit =
        c.result.contains("run") ? c.result["run"].value("commit", "unknown") : "not recorded";
    if (std::find(commits.begin(), commits.end(), commit) == commits.end())
      commits.push_back(commit);
  }
  out["cell_commits"] = commits;
  int collapsed = 0;
  for (const SweepCell& c : cells)
    if (c.result.contains("collapse"))
      collapsed += c.result["collapse"].value("collapsed_folds", 0);
  out["collapsed_folds"] = collapsed;
  // Logistic regression folds whose solver stopped at its iteration limit; cells computed before
  // cells kept the solver's figures are counted apart, as not recorded.
  int unconverged = 0, unrecorded = 0;
  for (const SweepCell& c : cells) {
    if (c.model != "lr") continue;
    const nlohmann::json* solver = SolverRecord(c);
    if (solver == nullptr) {
      ++unrecorded;
      continue;
    }
    for (const auto& f : (*solver)["folds"]) unconverged += f.value("converged", false) ? 0 : 1;
  }
  out["lr_unconverged_folds"] = unconverged;
  out["lr_cells_without_solver_record"] = unrecorded;
  nlohmann::json list = nlohmann::json::array();
  for (const SweepCell& c : cells) {
    nlohmann::json r = c.result;
    r.erase("roc");
    list.push_back(r);
  }
  out["cells"] = list;
  return out;
}

void PrintTables(const std::vector<SweepCell>& cells, const SweepTables& grid, std::ostream& out) {
  const bool seeds = MaxSeeds(cells) > 1;
  for (const std::string& m : grid.models) {
    for (const char* metric : {"accuracy", "f1", "auc"}) {
      // The JSON key is "accuracy"; the figure is the balanced accuracy, in percent.
      const std::string name = std::string(metric) == "accuracy" ? "balanced accuracy, %" : metric;
      out << "\n"
          << m << "  " << name << " (rows tau, columns eta, seconds; mean over folds"
          << (seeds ? " and seeds, then on a second line of each row the sd between seeds" : "")
          << ")\n";
      out << "tau\\eta";
      for (double eta : grid.etas) out << std::setw(8) << Num(eta);
      out << "\n";
      for (double tau : grid.taus) {
        out << std::setw(7) << Num(tau);
        for (double eta : grid.etas) {
          const SweepCell* c = eta <= tau + 1e-9 ? Find(cells, m, tau, eta) : nullptr;
          if (eta > tau + 1e-9)
            out << std::setw(8) << "";
          else if (c == nullptr)
            out << std::setw(8) << "-";
          else {
            char buf[16];
            std::snprintf(
                buf, sizeof buf, std::string(metric) == "accuracy" ? "%.2f" : "%.3f",
                std::string(metric) == "accuracy" ? 100 * Metric(c, metric) : Metric(c, metric));
            out << std::setw(8) << buf;
          }
        }
        out << "\n";
        if (!seeds) continue;
        out << std::setw(7) << "+-";
        for (double eta : grid.etas) {
          const double sd =
              eta <= tau + 1e-9 ? SeedSd(Find(cells, m, tau, eta), metric) : std::nan("");
          char buf[16] = "";
          if (eta <= tau + 1e-9) {
            if (std::isnan(sd))
              std::snprintf(buf, sizeof buf, "-");
            else
              std::snprintf(buf, sizeof buf, std::string(metric) == "accuracy" ? "%.2f" : "%.3f",
                            std::string(metric) == "accuracy" ? 100 * sd : sd);
          }
          out << std::setw(8) << buf;
        }
        out << "\n";
      }
    }
  }
  // What the tables' means hide: folds whose solver stopped at its limit, and collapsed folds.
  for (const std::string& m : grid.models)
    for (double tau : grid.taus)
      for (double eta : grid.etas) {
        const SweepCell* c = eta <= tau + 1e-9 ? Find(cells, m, tau, eta) : nullptr;
        if (c == nullptr) continue;
        const std::string where = m + " tau=" + Num(tau) + " eta=" + Num(eta);
        if (m == "lr") {
          const nlohmann::json* record = SolverRecord(*c);
          if (record == nullptr) {
            out << "SOLVER NOT RECORDED: " << where
                << ": the cell predates the solver's record; rerun it to see convergence\n";
          } else {
            const nlohmann::json& solver = *record;
            const int converged = solver.value("converged_folds", 0);
            const int folds = static_cast<int>(solver["folds"].size());
            if (converged < folds)
              out << "NOT CONVERGED: " << where << ": " << solver.value("name", "")
                  << " reached its tolerance in " << converged << " of " << folds
                  << " folds; the others stopped at the iteration limit\n";
          }
        }
        if (c->result.contains("collapse")) {
          const int collapsed = c->result["collapse"].value("collapsed_folds", 0);
          if (collapsed > 0)
            out << "COLLAPSE: " << where << ": " << collapsed << " of "
                << c->result["collapse"].value("folds", 0) << " folds\n";
        }
      }
}

Status WriteSweepPlots(const std::vector<SweepCell>& all_cells, const SweepTables& grid,
                       const std::string& dir) {
  const std::vector<SweepCell> cells = grid.Select(all_cells);
  const std::string caption = PlotCaption(SweepCaptionFacts(cells));
  std::vector<std::string> tau_labels, eta_labels;
  for (double t : grid.taus) tau_labels.push_back(Num(t));
  for (double e : grid.etas) eta_labels.push_back(Num(e));
  for (const std::string& m : grid.models) {
    if (grid.taus.size() < 2 || grid.etas.size() < 2) break;
    for (const char* metric : {"accuracy", "f1", "auc"}) {
      std::vector<std::vector<double>> values;
      for (double tau : grid.taus) {
        std::vector<double> row;
        for (double eta : grid.etas) {
          row.push_back(eta <= tau + 1e-9 ? Metric(Find(cells, m, tau, eta), metric)
                                          : std::nan(""));
        }
        values.push_back(row);
      }
      SED_RETURN_IF_ERROR(
          PlotHeatmap(values, tau_labels, eta_labels, "tau (s)", "eta (s)",
                      m + ": " + MetricDisplayName(metric) + " by observation window and buffer",
                      dir + "/heatmap_" + m + "_" + metric + ".png", caption));
    }
  }
  // Metrics across eta, one line per model, for each tau (the paper's Figure 4 at tau = 5), with
  // the sd over folds and, for cells of several seeds, the sd between seeds.
  for (double tau : grid.taus) {
    for (const char* metric : {"accuracy", "f1", "auc"}) {
      std::vector<NamedSeries> series;
      for (const std::string& m : grid.models) {
        NamedSeries s{m, {}, {}, {}};
        for (double eta : grid.etas) {
          const SweepCell* c = eta <= tau + 1e-9 ? Find(cells, m, tau, eta) : nullptr;
          s.y.push_back(Metric(c, metric));
          s.fold_sd.push_back(c ? c->result.at(metric).value("sd", std::nan("")) : std::nan(""));
          s.seed_sd.push_back(SeedSd(c, metric));
        }
        series.push_back(s);
      }
      const std::string name = MetricDisplayName(metric);
      SED_RETURN_IF_ERROR(PlotLines(series, eta_labels, "buffer eta (s)", name,
                                    name + " across eta, tau = " + Num(tau) + " s",
                                    dir + "/across_eta_tau" + Num(tau) + "_" + metric + ".png",
                                    caption));
    }
  }
  // ROC curves of every model at each cell that more than one model has.
  for (double tau : grid.taus) {
    for (double eta : grid.etas) {
      std::vector<NamedCurve> curves;
      for (const std::string& m : grid.models) {
        const SweepCell* c = Find(cells, m, tau, eta);
        if (c == nullptr || !c->result.contains("roc")) continue;
        NamedCurve curve{m, {}, Metric(c, "auc")};
        for (const auto& p : c->result["roc"])
          curve.points.push_back({p[0].get<double>(), p[1].get<double>(), 0});
        curves.push_back(curve);
      }
      if (curves.size() < 2) continue;
      SED_RETURN_IF_ERROR(
          PlotRocCurves(curves, "ROC, tau = " + Num(tau) + " s, eta = " + Num(eta) + " s",
                        dir + "/roc_tau" + Num(tau) + "_eta" + Num(eta) + ".png", caption));
    }
  }
  return Status::Ok();
}

}  // namespace sed
