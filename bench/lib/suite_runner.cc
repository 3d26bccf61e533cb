#include "bench/lib/suite_runner.h"

#include <cmath>
#include <map>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "base/status_macros.h"
#include "core/gradient_block.h"
#include "core/place_detector.h"
#include "core/place_memory.h"

namespace topos::bench {
namespace {

std::string R3(double x) { return absl::StrFormat("%.3f", x); }
std::string R2(double x) { return absl::StrFormat("%.2f", x); }

void AddPlaces(const PlaceMetrics& m, PlaceMetrics* sum) {
  sum->revisit_places += m.revisit_places;
  sum->with_counterpart += m.with_counterpart;
  sum->recognitions += m.recognitions;
  sum->true_recognitions += m.true_recognitions;
  sum->false_recognitions += m.false_recognitions;
  sum->learned_places += m.learned_places;
  sum->precision =
      sum->recognitions > 0 ? static_cast<double>(sum->true_recognitions) / sum->recognitions : 0.0;
  sum->recall = sum->with_counterpart > 0
                    ? static_cast<double>(sum->true_recognitions) / sum->with_counterpart
                    : 0.0;
}

// The headline retrieval row and its first sequence row, for the pair table.
struct Headline {
  double r1 = NAN, seq_r1 = NAN;
  int seq_k = 0;
};

Headline HeadlineRetrieval(const EvaluationReport& r) {
  Headline h;
  if (r.retrieval.empty()) return h;
  const std::string& first = r.retrieval.front().method;
  h.r1 = r.retrieval.front().metrics.recall_at_1;
  for (const RetrievalRow& row : r.retrieval) {
    if (row.sequence_length > 1 && row.method.rfind(first + "+seq", 0) == 0) {
      h.seq_r1 = row.metrics.recall_at_1;
      h.seq_k = row.sequence_length;
      break;
    }
  }
  return h;
}

std::string MaybeRatio(double x) { return std::isnan(x) ? "-" : R3(x); }

const std::vector<std::string> kSystemHeader = {
    "revisit places",      "with counterpart",     "recognised T",   "recognised F",
    "place precision",     "place recall",         "revisit frames", "frames with counterpart",
    "localised",           "loc precision",        "loc recall",     "fine recall",
    "places / 100 frames", "median frames / place"};

std::vector<std::string> SystemCells(const PlaceMetrics& p, const LocalisationMetrics& l) {
  return {absl::StrCat(p.revisit_places),
          absl::StrCat(p.with_counterpart),
          absl::StrCat(p.true_recognitions),
          absl::StrCat(p.false_recognitions),
          R3(p.precision),
          R3(p.recall),
          absl::StrCat(l.revisit_frames),
          absl::StrCat(l.with_counterpart),
          absl::StrCat(l.localised),
          R3(l.precision),
          R3(l.recall),
          R3(l.fine_recall),
          R2(l.granularity.places_per_100_frames),
          absl::StrFormat("%.1f", l.granularity.median_frames_per_place)};
}

std::vector<std::string> Join(std::vector<std::string> a, const std::vector<std::string>& b) {
  a.insert(a.end(), b.begin(), b.end());
  return a;
}

std::string SystemName(const EvaluationReport& r) {
  return absl::StrCat(r.illumination, ", tau_r ", R2(r.tau_r));
}

}  // namespace

absl::StatusOr<SuiteOutcome> RunSuite(const Suite& suite,
                                      const std::vector<const SuitePair*>& pairs,
                                      const EvaluationConfig& config, const std::string& data_dir,
                                      FeatureCache* cache, void (*progress)(const std::string&)) {
  SuiteOutcome out;
  std::map<std::string, Traversal> materialised;
  auto traversal = [&](const std::string& id) -> absl::StatusOr<const Traversal*> {
    auto it = materialised.find(id);
    if (it == materialised.end()) {
      const SuiteTraversal* spec = suite.Find(id);
      if (spec == nullptr)
        return absl::InvalidArgumentError(absl::StrCat("unknown traversal ", id));
      TOPOS_ASSIGN_OR_RETURN(Traversal t, MaterializeTraversal(*spec, data_dir));
      it = materialised.emplace(id, std::move(t)).first;
    }
    return &it->second;
  };
  std::map<std::string, size_t> group_index;
  for (const SuitePair* pair : pairs) {
    std::vector<Traversal> learn, revisit;
    std::vector<int> sizes;
    for (const auto& [ids, list] :
         {std::pair{&pair->learn, &learn}, std::pair{&pair->revisit, &revisit}}) {
      for (const std::string& id : *ids) {
        absl::StatusOr<const Traversal*> t = traversal(id);
        if (!t.ok()) {
          return absl::Status(t.status().code(),
                              absl::StrCat("pair ", pair->name, ": ", t.status().message()));
        }
        list->push_back(**t);  // shares a rendered site, copies paths
        sizes.push_back((*t)->size());
      }
    }
    for (int n : sizes) {
      if (n != sizes.front()) {
        return absl::InvalidArgumentError(absl::StrCat(
            "pair ", pair->name, ": traversals of different lengths cannot be aligned by index"));
      }
    }
    EvaluationConfig c = config;
    c.tolerance = pair->tolerance;
    absl::StatusOr<EvaluationReport> report =
        RunEvaluation(learn, revisit, CorrespondenceTable::ByIndex(sizes), c, cache);
    if (!report.ok()) {
      return absl::Status(report.status().code(),
                          absl::StrCat("pair ", pair->name, ": ", report.status().message()));
    }
    if (progress != nullptr) {
      progress(absl::StrFormat("%s: place P %.2f R %.2f (%d places), loc P %.2f R %.2f", pair->name,
                               report->places.precision, report->places.recall,
                               report->places.revisit_places, report->localisation.precision,
                               report->localisation.recall));
    }
    auto [it, inserted] = group_index.emplace(pair->group, out.groups.size());
    if (inserted) {
      GroupOutcome g;
      g.group = pair->group;
      g.split = pair->split;
      g.system.name = SystemName(*report);
      for (const ReferenceRow& r : report->references) g.references.push_back({r.name, {}, {}});
      out.groups.push_back(std::move(g));
    }
    GroupOutcome& g = out.groups[it->second];
    ++g.pairs;
    AddPlaces(report->places, &g.system.places);
    g.system.localisation = PoolLocalisation({g.system.localisation, report->localisation});
    for (size_t i = 0; i < report->references.size() && i < g.references.size(); ++i) {
      AddPlaces(report->references[i].places, &g.references[i].places);
      g.references[i].localisation =
          PoolLocalisation({g.references[i].localisation, report->references[i].localisation});
    }
    for (const RetrievalRow& row : report->retrieval) {
      const std::string name = row.illumination.empty()
                                   ? row.method
                                   : absl::StrCat(row.method, " (", row.illumination, ")");
      PooledRetrieval* p = nullptr;
      for (PooledRetrieval& x : g.retrieval) {
        if (x.method == name) p = &x;
      }
      if (p == nullptr) {
        g.retrieval.push_back({name, row.sequence_length});
        p = &g.retrieval.back();
      }
      const int q = row.metrics.queries_with_match;
      p->queries_with_match += q;
      p->hits_at_1 += static_cast<int>(std::lround(row.metrics.recall_at_1 * q));
      p->hits_at_5 += static_cast<int>(std::lround(row.metrics.recall_at_5 * q));
      p->recall_at_1 = static_cast<double>(p->hits_at_1) / p->queries_with_match;
      p->recall_at_5 = static_cast<double>(p->hits_at_5) / p->queries_with_match;
    }
    for (const DetectionRow& d : report->detection) {
      if (d.illumination != report->illumination) continue;
      bool is_revisit = false;
      for (const std::string& n : report->revisit_names) is_revisit |= n == d.traversal;
      if (!is_revisit) continue;
      g.detected += d.metrics.detected;
      g.detected_correct += d.metrics.correct;
      g.ground_truth_places += d.metrics.ground_truth_places;
      g.covered += d.metrics.covered;
    }
    out.pairs.push_back({*pair, std::move(*report)});
  }
  return out;
}

namespace {

// The group's pooled headline retrieval row and its first sequence row.
std::pair<const PooledRetrieval*, const PooledRetrieval*> GroupHeadline(const GroupOutcome& g) {
  if (g.retrieval.empty()) return {nullptr, nullptr};
  const PooledRetrieval* first = &g.retrieval.front();
  const std::string base = first->method.substr(0, first->method.find(' '));
  for (const PooledRetrieval& r : g.retrieval) {
    if (r.sequence_length > 1 && r.method.rfind(base + "+seq", 0) == 0) return {first, &r};
  }
  return {first, nullptr};
}

ReportTable SummaryTable(const SuiteOutcome& outcome) {
  ReportTable t{"suite_summary",
                "Summary per group (pooled; the configured pipeline, then the references)",
                {"group", "split", "pairs", "system", "revisit places", "recognised T + F",
                 "place P", "place R", "loc P", "loc R", "fine R", "places / 100 frames",
                 "median frames / place", "R@1", "R@1 seq"},
                {}};
  auto row = [&](const GroupOutcome& g, const PooledSystem& s, bool headline) {
    const auto [r1, seq] = GroupHeadline(g);
    const PlaceMetrics& p = s.places;
    const LocalisationMetrics& l = s.localisation;
    t.rows.push_back({g.group, SuiteSplitName(g.split), absl::StrCat(g.pairs), s.name,
                      absl::StrCat(p.revisit_places),
                      absl::StrCat(p.true_recognitions, " + ", p.false_recognitions),
                      R3(p.precision), R3(p.recall), R3(l.precision), R3(l.recall),
                      R3(l.fine_recall), R2(l.granularity.places_per_100_frames),
                      absl::StrFormat("%.1f", l.granularity.median_frames_per_place),
                      headline && r1 ? R3(r1->recall_at_1) : "",
                      headline && seq ? absl::StrCat(R3(seq->recall_at_1), " (k ",
                                                     seq->sequence_length, ")")
                                      : ""});
  };
  for (const GroupOutcome& g : outcome.groups) {
    row(g, g.system, true);
    for (const PooledSystem& ref : g.references) row(g, ref, false);
  }
  return t;
}

}  // namespace

std::vector<ReportTable> SuiteTables(const SuiteOutcome& outcome) {
  ReportTable pairs{
      "suite_pairs", "Suite pairs", Join({"group", "split", "pair", "system"}, kSystemHeader), {}};
  pairs.header.push_back("R@1");
  pairs.header.push_back("R@1 with sequence");
  for (const PairOutcome& p : outcome.pairs) {
    const EvaluationReport& r = p.report;
    const Headline h = HeadlineRetrieval(r);
    const std::vector<std::string> key = {p.pair.group, SuiteSplitName(p.pair.split), p.pair.name};
    pairs.rows.push_back(Join(
        Join(key, {SystemName(r)}),
        Join(SystemCells(r.places, r.localisation), {MaybeRatio(h.r1), MaybeRatio(h.seq_r1)})));
    for (const ReferenceRow& ref : r.references) {
      pairs.rows.push_back(Join(Join(key, {absl::StrCat("reference: ", ref.name)}),
                                Join(SystemCells(ref.places, ref.localisation), {"", ""})));
    }
  }
  ReportTable groups{"suite_groups",
                     "Suite groups (pooled)",
                     Join({"group", "split", "pairs", "system"}, kSystemHeader),
                     {}};
  groups.header.push_back("detection precision");
  groups.header.push_back("detection recall");
  for (const GroupOutcome& g : outcome.groups) {
    const std::vector<std::string> key = {g.group, SuiteSplitName(g.split), absl::StrCat(g.pairs)};
    const std::string dp =
        g.detected > 0 ? R3(static_cast<double>(g.detected_correct) / g.detected) : "-";
    const std::string dr = g.ground_truth_places > 0
                               ? R3(static_cast<double>(g.covered) / g.ground_truth_places)
                               : "-";
    groups.rows.push_back(
        Join(Join(key, {g.system.name}),
             Join(SystemCells(g.system.places, g.system.localisation), {dp, dr})));
    for (const PooledSystem& ref : g.references) {
      groups.rows.push_back(Join(Join(key, {absl::StrCat("reference: ", ref.name)}),
                                 Join(SystemCells(ref.places, ref.localisation), {"", ""})));
    }
  }
  ReportTable retrieval{"suite_retrieval",
                        "Suite retrieval (pooled)",
                        {"group", "split", "row", "sequence k", "queries with match", "R@1", "R@5"},
                        {}};
  for (const GroupOutcome& g : outcome.groups) {
    for (const PooledRetrieval& r : g.retrieval) {
      retrieval.rows.push_back({g.group, SuiteSplitName(g.split), r.method,
                                absl::StrCat(r.sequence_length), absl::StrCat(r.queries_with_match),
                                R3(r.recall_at_1), R3(r.recall_at_5)});
    }
  }
  return {SummaryTable(outcome), pairs, groups, retrieval};
}

std::string SuiteToMarkdown(const SuiteOutcome& outcome) {
  std::string out;
  if (!outcome.configuration.empty()) absl::StrAppend(&out, "## ", outcome.configuration, "\n\n");
  std::vector<ReportTable> tables = SuiteTables(outcome);
  absl::StrAppend(&out, "### ", tables[0].title, "\n\n", TableToMarkdown(tables[0]), "\n");
  // Per group: its pairs (the pipeline's row), then the pooled rows.
  for (const GroupOutcome& g : outcome.groups) {
    ReportTable t{"", "", Join({"pair"}, kSystemHeader), {}};
    t.header.push_back("R@1");
    t.header.push_back("R@1 with sequence");
    for (const PairOutcome& p : outcome.pairs) {
      if (p.pair.group != g.group) continue;
      const Headline h = HeadlineRetrieval(p.report);
      t.rows.push_back(
          Join(Join({p.pair.name}, SystemCells(p.report.places, p.report.localisation)),
               {MaybeRatio(h.r1), MaybeRatio(h.seq_r1)}));
    }
    t.rows.push_back(Join(Join({absl::StrCat("**pooled** (", g.system.name, ")")},
                               SystemCells(g.system.places, g.system.localisation)),
                          {"", ""}));
    for (const PooledSystem& ref : g.references) {
      t.rows.push_back(Join(Join({absl::StrCat("pooled reference: ", ref.name)},
                                 SystemCells(ref.places, ref.localisation)),
                            {"", ""}));
    }
    absl::StrAppend(&out, "### ", g.group, " (", SuiteSplitName(g.split), ", ", g.pairs, " pairs",
                    g.system.places.revisit_places < 30 ? ", fewer than 30 revisit places" : "",
                    ")\n\n", TableToMarkdown(t), "\n");
  }
  absl::StrAppend(&out, "### Pooled groups\n\n", TableToMarkdown(tables[2]), "\n");
  absl::StrAppend(&out, "### Pooled retrieval\n\n", TableToMarkdown(tables[3]), "\n");
  return out;
}

namespace {
// Values per column of the gradient block (cv::HOGDescriptor orders blocks
// column by column: 3 blocks of 36 values): the unit of a sideways shift.
constexpr int kGradientBlockColumnValues =
    GradientBlock::kLength / (GradientBlock::kWidth / GradientBlock::kCellSize - 1);
}  // namespace

absl::Status SetSweepParameter(const std::string& name, double value, EvaluationConfig* c) {
  const int as_int = static_cast<int>(std::lround(value));
  const bool integral = std::abs(value - as_int) < 1e-9;
  auto need_int = [&]() -> absl::Status {
    if (!integral) {
      return absl::InvalidArgumentError(absl::StrCat(name, " takes integers, got ", value));
    }
    return absl::OkStatus();
  };
  if (name == "tau_kappa") {
    c->detector.intensity_coherency_threshold = value;
  } else if (name == "tau_kappa_hue") {
    c->detector.hue_coherency_threshold = value;
  } else if (name == "tau_mu") {
    c->detector.min_value_mean = value;
  } else if (name == "tau_sigma") {
    c->detector.min_value_variance = value;
  } else if (name == "tau_w") {
    TOPOS_RETURN_IF_ERROR(need_int());
    c->detector.min_window_length = as_int;
  } else if (name == "tau_n") {
    TOPOS_RETURN_IF_ERROR(need_int());
    c->detector.window_close_length = as_int;
  } else if (name == "tau_p") {
    TOPOS_RETURN_IF_ERROR(need_int());
    c->detector.min_place_frames = as_int;
  } else if (name == "gamma") {
    c->memory.svm.gamma = value;
  } else if (name == "nu") {
    c->memory.svm.nu = value;
  } else if (name == "tau_r") {
    c->memory.recognition_threshold = value;
  } else if (name == "segmentation") {
    TOPOS_RETURN_IF_ERROR(need_int());
    c->detector.segmentation = static_cast<Segmentation>(as_int);
  } else if (name == "change_window") {
    TOPOS_RETURN_IF_ERROR(need_int());
    c->detector.change_window = as_int;
  } else if (name == "change_threshold") {
    c->detector.change_threshold = value;
  } else if (name == "stream_mean_prior") {
    TOPOS_RETURN_IF_ERROR(need_int());
    c->detector.stream_mean_prior_frames = as_int;
  } else if (name == "rule") {
    TOPOS_RETURN_IF_ERROR(need_int());
    c->memory.rule = static_cast<RecognitionRule>(as_int);
    // As MapConfig: the tree walk retrains at once (set retrain_budget after
    // the rule to measure it with a budget).
    if (c->memory.rule == RecognitionRule::kTreeWalk) c->memory.node_retrain_budget = -1;
  } else if (name == "margin") {
    c->memory.recognition_margin = value;
  } else if (name == "sequence_margin") {
    c->memory.sequence_margin = value;
  } else if (name == "sequence_hops") {
    TOPOS_RETURN_IF_ERROR(need_int());
    c->memory.sequence_hops = as_int;
  } else if (name == "path_threshold") {
    c->memory.path_threshold = value;
  } else if (name == "path_vote") {
    c->memory.path_vote_fraction = value;
  } else if (name == "band_threshold") {
    c->memory.band_threshold = value;
  } else if (name == "band_margin") {
    c->memory.band_margin = value;
  } else if (name == "band_fraction") {
    c->memory.band_fraction = value;
  } else if (name == "min_votes") {
    c->memory.min_own_place_svm_votes = value;
  } else if (name == "band_veto") {
    TOPOS_RETURN_IF_ERROR(need_int());
    c->memory.band_veto = as_int != 0;
  } else if (name == "path_length") {
    TOPOS_RETURN_IF_ERROR(need_int());
    c->memory.path_length = as_int;
  } else if (name == "retrain_budget") {
    // Bounded retraining (core/place_memory.h); -1 = unlimited.
    TOPOS_RETURN_IF_ERROR(need_int());
    c->memory.node_retrain_budget = as_int;
  } else if (name == "column_shift") {
    // The gradient block's place view: 7 block columns of 108 values.
    TOPOS_RETURN_IF_ERROR(need_int());
    c->memory.max_column_shift = as_int;
    c->memory.view_column_length = as_int > 0 ? kGradientBlockColumnValues : 0;
  } else {
    return absl::InvalidArgumentError(absl::StrCat(
        "unknown sweep parameter '", name,
        "' (tau_kappa, tau_kappa_hue, tau_mu, tau_sigma, tau_w, tau_n, tau_p, gamma, nu, tau_r, "
        "segmentation, change_window, change_threshold, stream_mean_prior, rule, margin, "
        "sequence_margin, sequence_hops, path_threshold, path_length, path_vote, band_threshold, "
        "band_margin, band_fraction, min_votes, band_veto, retrain_budget, column_shift)"));
  }
  TOPOS_RETURN_IF_ERROR(c->detector.Validate());
  return c->memory.Validate();
}

absl::StatusOr<ReportTable> RunSweep(const Suite& suite, const std::vector<const SuitePair*>& pairs,
                                     const EvaluationConfig& config, const std::string& data_dir,
                                     FeatureCache* cache, const std::string& parameter,
                                     const std::vector<double>& values,
                                     void (*progress)(const std::string&)) {
  ReportTable t{"sweep_" + parameter,
                absl::StrCat("Sweep of ", parameter),
                Join({"parameter", "value", "group", "split", "pairs"}, kSystemHeader),
                {}};
  for (double v : values) {
    EvaluationConfig c = config;
    c.retrieval = false;  // retrieval does not depend on detector or memory settings
    TOPOS_RETURN_IF_ERROR(SetSweepParameter(parameter, v, &c));
    TOPOS_ASSIGN_OR_RETURN(SuiteOutcome o, RunSuite(suite, pairs, c, data_dir, cache, nullptr));
    for (const GroupOutcome& g : o.groups) {
      t.rows.push_back(Join({parameter, absl::StrFormat("%g", v), g.group, SuiteSplitName(g.split),
                             absl::StrCat(g.pairs)},
                            SystemCells(g.system.places, g.system.localisation)));
    }
    if (progress != nullptr) progress(absl::StrFormat("%s = %g done", parameter, v));
  }
  return t;
}

}  // namespace topos::bench
