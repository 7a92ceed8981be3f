// train_sed eaf-dump FILE [--json F|-]: the tiers of an ELAN file with their annotation counts,
// time ranges and (when few) their distinct values, as an aligned table or as JSON.
#include <algorithm>
#include <cstdio>
#include <memory>
#include <nlohmann/json.hpp>
#include <set>
#include <string>
#include <vector>

#include "cli.h"
#include "sedmon/cli_main.h"
#include "sedmon/elan.h"

namespace sed::cli {
namespace {

constexpr size_t kMaxListedValues = 10;

struct TierSummary {
  const ElanTier* tier = nullptr;
  double first_start = 0, last_end = 0;
  std::set<std::string> values;
};

TierSummary Summarise(const ElanTier& tier) {
  TierSummary s;
  s.tier = &tier;
  if (!tier.annotations.empty()) {
    s.first_start = tier.annotations.front().start;
    s.last_end = tier.annotations.front().end;
  }
  for (const ElanAnnotation& a : tier.annotations) {
    s.last_end = std::max(s.last_end, a.end);
    s.values.insert(a.value);
  }
  return s;
}

std::string ValuesCell(const TierSummary& s) {
  if (s.values.size() > kMaxListedValues)
    return "(" + std::to_string(s.values.size()) + " distinct)";
  std::string out;
  for (const std::string& v : s.values) {
    if (!out.empty()) out += " ";
    const bool quote = v.empty() || v.find(' ') != std::string::npos;
    out += quote ? "\"" + v + "\"" : v;
  }
  return out;
}

std::string Seconds(double t) {
  char buf[32];
  std::snprintf(buf, sizeof(buf), "%.3f", t);
  return buf;
}

void PrintTable(const ElanDocument& doc, const std::vector<TierSummary>& tiers) {
  std::vector<std::vector<std::string>> rows = {
      {"tier", "type", "parent", "ref", "annotations", "first_start", "last_end", "values"}};
  for (const TierSummary& s : tiers) {
    const ElanTier& t = *s.tier;
    const bool empty = t.annotations.empty();
    rows.push_back({t.id, t.linguistic_type, t.parent_ref.empty() ? "-" : t.parent_ref,
                    t.is_reference ? "yes" : "no", std::to_string(t.annotations.size()),
                    empty ? "-" : Seconds(s.first_start), empty ? "-" : Seconds(s.last_end),
                    ValuesCell(s)});
  }
  std::vector<size_t> width(rows[0].size(), 0);
  for (const auto& row : rows) {
    for (size_t c = 0; c < row.size(); ++c) width[c] = std::max(width[c], row[c].size());
  }
  std::printf("%s: EAF %s, %zu tiers\n", doc.source.c_str(), doc.format.c_str(), doc.tiers.size());
  for (const auto& row : rows) {
    std::string line;
    for (size_t c = 0; c < row.size(); ++c) {
      const bool numeric = c >= 4 && c <= 6;
      const std::string pad(width[c] - row[c].size(), ' ');
      line += numeric ? pad + row[c] : row[c] + (c + 1 < row.size() ? pad : "");
      if (c + 1 < row.size()) line += "  ";
    }
    std::printf("%s\n", line.c_str());
  }
}

nlohmann::json TiersJson(const ElanDocument& doc, const std::vector<TierSummary>& tiers) {
  nlohmann::json j;
  j["source"] = doc.source;
  j["format"] = doc.format;
  j["tiers"] = nlohmann::json::array();
  for (const TierSummary& s : tiers) {
    const ElanTier& t = *s.tier;
    nlohmann::json tj = {{"id", t.id},
                         {"linguistic_type", t.linguistic_type},
                         {"parent", t.parent_ref},
                         {"participant", t.participant},
                         {"annotator", t.annotator},
                         {"reference", t.is_reference},
                         {"annotations", t.annotations.size()},
                         {"distinct_values", s.values.size()}};
    if (!t.annotations.empty()) {
      tj["first_start"] = s.first_start;
      tj["last_end"] = s.last_end;
    } else {
      tj["first_start"] = nullptr;
      tj["last_end"] = nullptr;
    }
    if (s.values.size() <= kMaxListedValues) tj["values"] = s.values;
    j["tiers"].push_back(tj);
  }
  return j;
}

const bool kRegistered = RegisterCommands(/*order=*/20, [](CLI::App& app) {
  auto* cmd = app.add_subcommand(
      "eaf-dump",
      "List the tiers of an ELAN .eaf file: type, parent, annotation count, time "
      "range (seconds) and distinct values when there are at most 10");
  auto file = std::make_shared<std::string>();
  auto json = std::make_shared<std::string>();
  cmd->add_option("FILE", *file, "ELAN file (EAF 2.7-3.0)")->required();
  cmd->add_option("--json", *json,
                  "Write the tiers as JSON to this file ('-': stdout, instead of the table)");
  cmd->callback([file, json] {
    ExitOnError(CheckOutputs({{"--json", *json}}));
    StatusOr<ElanDocument> doc = ReadElanFile(*file);
    ExitOnError(doc.status());
    std::vector<TierSummary> tiers;
    for (const ElanTier& t : doc->tiers) tiers.push_back(Summarise(t));
    // The table is the output unless the JSON takes stdout: a file beside it keeps the table.
    if (*json != "-") PrintTable(*doc, tiers);
    if (!json->empty()) ExitOnError(WriteJsonReport(*json, TiersJson(*doc, tiers)));
  });
});

}  // namespace
}  // namespace sed::cli
