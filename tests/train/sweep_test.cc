#include "sedmon/sweep.h"

#include <gtest/gtest.h>
#include <signal.h>

#include <chrono>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <map>
#include <set>
#include <sstream>
#include <string>
#include <thread>
#include <tuple>

#include "sedmon/daemon_process.h"

namespace sed {
namespace {

namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;

std::string TrainSed() { return std::string(SED_BINARY_DIR) + "/bin/train_sed"; }

std::set<std::string> CellFiles(const std::string& dir) {
  std::set<std::string> out;
  std::error_code ec;
  for (const auto& e : fs::directory_iterator(dir, ec)) {
    const std::string name = e.path().filename().string();
    if (name.rfind("cell_", 0) == 0 && e.path().extension() == ".json") out.insert(name);
  }
  return out;
}

int CountLines(const std::string& text, const std::string& needle) {
  int n = 0;
  std::istringstream lines(text);
  for (std::string line; std::getline(lines, line);) n += line.find(needle) != std::string::npos;
  return n;
}

// A synthetic corpus of `interactions` short interactions (scale 0.1), its log in `log`.
void SynthTinyCorpus(const std::string& corpus, int interactions, const std::string& log) {
  auto pid =
      SpawnLogged({TrainSed(), "corpus", "synth", "--out", corpus, "--interactions",
                   std::to_string(interactions), "--duration-scale", "0.1", "--threads", "1"},
                  log);
  ASSERT_TRUE(pid.ok()) << pid.status().ToString();
  ASSERT_EQ(WaitExit(*pid), 0) << ReadTextFile(log);
}

TEST(SweepTest, ParseRangeForms) {
  EXPECT_EQ(*ParseRange("5", "--tau"), (std::vector<double>{5}));
  EXPECT_EQ(*ParseRange("1,2,5", "--tau"), (std::vector<double>{1, 2, 5}));
  EXPECT_EQ(*ParseRange("0-3:1.5", "--tau"), (std::vector<double>{0, 1.5, 3}));
  EXPECT_FALSE(ParseRange("3-1", "--tau").ok());
  EXPECT_FALSE(ParseRange("x", "--tau").ok());
}

// --cell-index K and $SLURM_ARRAY_TASK_ID index this list: its order is the sweep's, and a cell
// with eta > tau is not in it (so no index is a silent no-op).
TEST(SweepTest, CellsAreNumberedInTheSweepsOrderWithoutEtaAboveTau) {
  const SweepTables grid{{"lr", "dnn"}, {1, 2}, {0, 1.5}};
  const std::vector<SweepCellKey> cells = grid.Cells();
  std::vector<std::string> names;
  for (const SweepCellKey& c : cells)
    names.push_back(c.model + " " + std::to_string(c.tau) + " " + std::to_string(c.eta));
  EXPECT_EQ(names, (std::vector<std::string>{"lr 1.000000 0.000000", "lr 2.000000 0.000000",
                                             "lr 2.000000 1.500000", "dnn 1.000000 0.000000",
                                             "dnn 2.000000 0.000000", "dnn 2.000000 1.500000"}));
  EXPECT_TRUE((SweepTables{{"lr"}, {1}, {2}}.Cells().empty()));
}

// A `train_sed sweep` killed (SIGKILL) after some of its cells, then run again with the same
// flags: the finished cells are reused, byte for byte and not recomputed, the others computed, and
// the merged table has every cell.
TEST(SweepTest, KilledSweepResumesFromItsFinishedCells) {
  const fs::path dir = fs::path(SED_BINARY_DIR) / "test_tmp" / "sweep_resume";
  fs::remove_all(dir);
  fs::create_directories(dir);
  const std::string corpus = (dir / "corpus").string(), state = (dir / "state").string();
  const std::string log = (dir / "run.log").string();
  ASSERT_NO_FATAL_FAILURE(SynthTinyCorpus(corpus, 4, log));
  // 6 cells of a small DNN (eta 0 at 6 taus).
  const std::vector<std::string> sweep = {
      TrainSed(),  "sweep",     "--corpus",        corpus, "--model",       "dnn",
      "--tau",     "0.5-3:0.5", "--eta",           "0",    "--folds",       "2",
      "--draws",   "1",         "--max-epochs",    "3",    "--hidden1",     "8",
      "--hidden2", "4",         "--train-threads", "1",    "--calibration", "none",
      "--state",   state};
  const std::string first_log = (dir / "first.log").string();
  auto first = SpawnLogged(sweep, first_log);
  ASSERT_TRUE(first.ok()) << first.status().ToString();
  const auto deadline = Clock::now() + std::chrono::seconds(120);
  while (CellFiles(state).size() < 2 && Clock::now() < deadline) {
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  ::kill(*first, SIGKILL);
  const int rc = WaitExit(*first);
  const std::set<std::string> done = CellFiles(state);
  ASSERT_EQ(rc, 128 + SIGKILL) << "the sweep ended before the kill:\n" << ReadTextFile(first_log);
  ASSERT_GE(done.size(), 2u) << ReadTextFile(first_log);
  ASSERT_LT(done.size(), 6u) << "the kill came after the last cell";
  std::map<std::string, std::string> bytes;
  std::map<std::string, fs::file_time_type> mtimes;
  for (const std::string& f : done) {
    bytes[f] = ReadTextFile((fs::path(state) / f).string());
    mtimes[f] = fs::last_write_time(fs::path(state) / f);
  }

  const std::string second_log = (dir / "second.log").string();
  auto second = SpawnLogged(sweep, second_log);
  ASSERT_TRUE(second.ok());
  ASSERT_EQ(WaitExit(*second), 0) << ReadTextFile(second_log);
  const std::string text = ReadTextFile(second_log);
  EXPECT_EQ(CountLines(text, "[sweep]   reused"), static_cast<int>(done.size())) << text;
  EXPECT_EQ(CountLines(text, "[sweep]   done:"), 6 - static_cast<int>(done.size())) << text;
  EXPECT_EQ(CellFiles(state).size(), 6u);
  for (const std::string& f : done) {
    EXPECT_EQ(ReadTextFile((fs::path(state) / f).string()), bytes[f]) << f;
    EXPECT_EQ(fs::last_write_time(fs::path(state) / f), mtimes[f]) << f << " was rewritten";
  }
  auto cells = LoadCells(state);
  ASSERT_TRUE(cells.ok()) << cells.status().ToString();
  EXPECT_EQ(cells->size(), 6u);
  // The table printed at the end has no missing cell.
  EXPECT_EQ(text.find("       -"), std::string::npos) << text;
}

// A cell file of one seed keeps the settings it had before seeds existed (its state folder stays
// reusable); other seeds, fold seeds or restarts are part of the key.
TEST(SweepTest, CellSettingsNameSeedsOnlyWhenThereAreSeveral) {
  CvOptions o;
  const nlohmann::json one = CellSettings(o, "f");
  EXPECT_FALSE(one.contains("seeds"));
  EXPECT_FALSE(one.contains("fold_seed"));
  EXPECT_FALSE(one.contains("restarts"));
  o.seeds = 3;
  o.fold_seed = 7;
  o.restarts = 1;
  const nlohmann::json three = CellSettings(o, "f");
  EXPECT_EQ(three["seeds"], 3);
  EXPECT_EQ(three["fold_seed"], 7);
  EXPECT_EQ(three["restarts"], 1);
}

// sweep --seeds 2: the cell holds both runs and the sd between them, which the tables carry.
TEST(SweepTest, SeedsGiveEveryCellItsSpreadBetweenSeeds) {
  const fs::path dir = fs::path(SED_BINARY_DIR) / "test_tmp" / "sweep_seeds";
  fs::remove_all(dir);
  fs::create_directories(dir);
  const std::string corpus = (dir / "corpus").string(), state = (dir / "state").string();
  const std::string log = (dir / "run.log").string(), json = (dir / "sweep.json").string();
  ASSERT_NO_FATAL_FAILURE(SynthTinyCorpus(corpus, 5, log));
  auto pid = SpawnLogged(
      {TrainSed(),  "sweep", "--corpus",  corpus, "--model",         "dnn", "--tau",         "1",
       "--eta",     "0",     "--folds",   "2",    "--draws",         "1",   "--max-epochs",  "2",
       "--hidden1", "8",     "--hidden2", "4",    "--train-threads", "1",   "--calibration", "none",
       "--seeds",   "2",     "--state",   state,  "--json",          json},
      log);
  ASSERT_TRUE(pid.ok());
  ASSERT_EQ(WaitExit(*pid), 0) << ReadTextFile(log);
  auto cells = LoadCells(state);
  ASSERT_TRUE(cells.ok()) << cells.status().ToString();
  ASSERT_EQ(cells->size(), 1u);
  const nlohmann::json& cell = (*cells)[0].result;
  ASSERT_EQ(cell["seeds"].size(), 2u);
  EXPECT_EQ(cell["settings"]["seeds"], 2);
  const double a = cell["seeds"][0]["auc"]["mean"].get<double>();
  const double b = cell["seeds"][1]["auc"]["mean"].get<double>();
  EXPECT_NEAR(cell["auc"]["seed_sd"].get<double>(), std::fabs(a - b) / std::sqrt(2.0), 1e-12);
  const nlohmann::json tables = nlohmann::json::parse(ReadTextFile(json));
  EXPECT_EQ(tables["seeds_max"], 2);
  EXPECT_NEAR(tables["seed_sd"]["dnn"]["auc"][0][0].get<double>(),
              cell["auc"]["seed_sd"].get<double>(), 1e-12);
  EXPECT_NE(ReadTextFile(log).find("the sd between seeds"), std::string::npos) << ReadTextFile(log);
}

// Logistic regression's solver: a cell records, per fold, whether it reached its tolerance, and
// the sweep's text says which cells stopped at the iteration limit (1 pass cannot converge here;
// a loose tolerance with many passes does).
TEST(SweepTest, ACellSaysWhetherLogisticRegressionConverged) {
  const fs::path dir = fs::path(SED_BINARY_DIR) / "test_tmp" / "sweep_solver";
  fs::remove_all(dir);
  fs::create_directories(dir);
  const std::string corpus = (dir / "corpus").string();
  const std::string log = (dir / "run.log").string();
  ASSERT_NO_FATAL_FAILURE(SynthTinyCorpus(corpus, 4, log));
  auto sweep = [&](const std::string& name, const std::string& max_iter, const std::string& tol) {
    const std::string state = (dir / name).string(), log = (dir / (name + ".log")).string();
    auto pid = SpawnLogged({TrainSed(),
                            "sweep",
                            "--corpus",
                            corpus,
                            "--model",
                            "lr",
                            "--tau",
                            "1",
                            "--eta",
                            "0",
                            "--folds",
                            "2",
                            "--draws",
                            "1",
                            "--calibration",
                            "none",
                            "--lr-solver",
                            "liblinear",
                            "--liblinear-max-iter",
                            max_iter,
                            "--liblinear-tol",
                            tol,
                            "--state",
                            state},
                           log);
    EXPECT_TRUE(pid.ok());
    EXPECT_EQ(WaitExit(*pid), 0) << ReadTextFile(log);
    auto cells = LoadCells(state);
    EXPECT_TRUE(cells.ok() && cells->size() == 1u);
    return std::make_pair(cells.ok() && !cells->empty() ? (*cells)[0].result : nlohmann::json(),
                          ReadTextFile(log));
  };
  const auto [stopped, stopped_text] = sweep("one_pass", "1", "1e-12");
  ASSERT_TRUE(stopped["solver"].is_object()) << stopped.dump();
  EXPECT_EQ(stopped["solver"]["name"], "liblinear-dual-cd");
  EXPECT_EQ(stopped["solver"]["converged_folds"], 0);
  ASSERT_EQ(stopped["solver"]["folds"].size(), 2u);
  for (const auto& f : stopped["solver"]["folds"]) {
    EXPECT_EQ(f["iterations"], 1);
    EXPECT_FALSE(f["converged"].get<bool>());
    EXPECT_TRUE(f.contains("dual_max_violation"));
  }
  EXPECT_NE(stopped_text.find(
                "NOT CONVERGED: lr tau=1 eta=0: liblinear-dual-cd reached its tolerance in 0 "
                "of 2 folds"),
            std::string::npos)
      << stopped_text;
  EXPECT_NE(stopped_text.find("liblinear-dual-cd converged in 0 of 2 folds"), std::string::npos);

  const auto [solved, solved_text] = sweep("solved", "1000", "0.5");
  EXPECT_EQ(solved["solver"]["converged_folds"], 2) << solved.dump();
  EXPECT_EQ(solved_text.find("NOT CONVERGED"), std::string::npos) << solved_text;
}

// A cell file as a sweep writes it, with the fields the tables and pictures read.
nlohmann::json FakeCell(const std::string& model, double tau, double eta, int seeds) {
  nlohmann::json metric = {{"mean", 0.6 + 0.01 * tau + 0.001 * eta}, {"sd", 0.02}};
  if (seeds > 1) metric["seed_sd"] = 0.01;
  return {{"settings", {{"model", model}, {"tau", tau}, {"eta", eta}, {"protocol", "paper"}}},
          {"corpus", {{"name", "full"}, {"synthetic", true}}},
          {"run", {{"commit", "abc1234"}}},
          {"accuracy", metric},
          {"f1", metric},
          {"auc", metric},
          {"seeds_count", seeds},
          {"roc", {{0, 0}, {0.5, 0.7}, {1, 1}}}};
}

void WriteFakeCells(const std::string& state) {
  fs::create_directories(state);
  for (double tau : {4.0, 5.0})
    for (double eta : {0.0, 1.0}) {
      std::ofstream(state + "/" + CellFileName("lstm", tau, eta)) << FakeCell("lstm", tau, eta, 1);
    }
  for (double eta : {0.0, 1.0})
    std::ofstream(state + "/" + CellFileName("lr", 5, eta)) << FakeCell("lr", 5, eta, 3);
}

// The state folder of tools/regenerate_results.sh holds Table 2's cells and Figure 4's: a merge
// of a subset (--model/--tau/--eta) reports only that subset's cells, and a one-tau merge writes no
// heat map (it would overwrite the full grid's with a one-row one).
TEST(SweepTest, MergeOfASubsetReportsOnlyThatSubset) {
  const fs::path dir = fs::path(SED_BINARY_DIR) / "test_tmp" / "sweep_merge_subset";
  fs::remove_all(dir);
  const std::string state = (dir / "state").string(), log = (dir / "run.log").string();
  WriteFakeCells(state);
  const std::string full_json = (dir / "full.json").string(),
                    sub_json = (dir / "sub.json").string();
  const std::string img = (dir / "img").string();
  for (const auto& [models, taus, json] :
       {std::tuple<std::string, std::string, std::string>{"lstm", "4,5", full_json},
        {"lr,lstm", "5", sub_json}}) {
    auto pid = SpawnLogged({TrainSed(), "sweep", "--merge", "--state", state, "--model", models,
                            "--tau", taus, "--eta", "0,1", "--json", json, "--plots", img},
                           log);
    ASSERT_TRUE(pid.ok());
    ASSERT_EQ(WaitExit(*pid), 0) << ReadTextFile(log);
  }
  const nlohmann::json full = nlohmann::json::parse(ReadTextFile(full_json));
  const nlohmann::json sub = nlohmann::json::parse(ReadTextFile(sub_json));
  EXPECT_EQ(full["cells"].size(), 4u);  // lstm at tau 4 and 5, not lr's
  ASSERT_EQ(sub["cells"].size(), 4u);   // lr and lstm at tau 5, not lstm at tau 4
  for (const auto& c : sub["cells"]) EXPECT_EQ(c["settings"]["tau"], 5.0) << c.dump();
  EXPECT_EQ(full["seeds_max"], 1);
  EXPECT_EQ(sub["seeds_min"], 1);
  EXPECT_EQ(sub["seeds_max"], 3);
  EXPECT_EQ(sub["caption"], "synthetic corpus, protocol paper, 1-3 seeds");
  EXPECT_EQ(full["caption"], "synthetic corpus, protocol paper, 1 seed");
  EXPECT_EQ(sub["cell_commits"], nlohmann::json({"abc1234"}));
  // The heat map is the two-tau grid's, written by the first merge only (the second merge, of one
  // tau, wrote none: lr has no heat map).
  EXPECT_TRUE(fs::exists(img + "/heatmap_lstm_accuracy.png"));
  EXPECT_FALSE(fs::exists(img + "/heatmap_lr_accuracy.png"));
  EXPECT_TRUE(fs::exists(img + "/across_eta_tau5_accuracy.png"));
  EXPECT_TRUE(fs::exists(img + "/roc_tau5_eta1.png"));
}

TEST(SweepTest, SelectKeepsTheGridsCellsOnly) {
  std::vector<SweepCell> cells;
  for (double tau : {4.0, 5.0}) cells.push_back({"lstm", tau, 0, FakeCell("lstm", tau, 0, 1)});
  cells.push_back({"lr", 5, 0, FakeCell("lr", 5, 0, 1)});
  cells.push_back({"lstm", 5, 2, FakeCell("lstm", 5, 2, 1)});  // eta outside the grid
  const SweepTables grid{{"lstm"}, {5}, {0, 1}};
  const std::vector<SweepCell> kept = grid.Select(cells);
  ASSERT_EQ(kept.size(), 1u);
  EXPECT_EQ(kept[0].tau, 5);
  EXPECT_EQ(kept[0].model, "lstm");
  EXPECT_EQ(grid.ToJson(cells)["cells"].size(), 1u);
}

}  // namespace
}  // namespace sed
