#include "bench/lib/evaluation_report.h"

#include <cmath>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "absl/strings/str_join.h"
#include "bench/lib/json_string.h"
#include "bench/lib/pr_plot.h"

namespace topos::bench {
namespace {

std::string Ratio(double x) { return absl::StrFormat("%.3f", x); }
std::string Ms(double x) { return absl::StrFormat("%.3f", x); }
std::string Tau(double x) { return absl::StrFormat("%.2f", x); }
std::string YesNo(bool b) { return b ? "yes" : "no"; }

std::string JsonNumber(double x) {
  if (!std::isfinite(x)) return "null";
  return absl::StrFormat("%.6g", x);
}

std::string JsonBool(bool b) { return b ? "true" : "false"; }

std::string JsonNames(const std::vector<std::string>& v) {
  std::string s = "[";
  for (size_t i = 0; i < v.size(); ++i) s += (i ? ", " : "") + JsonString(v[i]);
  return s + "]";
}

std::string JsonPlaceMetrics(const PlaceMetrics& m) {
  return absl::StrCat(
      "{\"revisit_places\": ", m.revisit_places, ", \"with_counterpart\": ", m.with_counterpart,
      ", \"recognitions\": ", m.recognitions, ", \"true_recognitions\": ", m.true_recognitions,
      ", \"false_recognitions\": ", m.false_recognitions,
      ", \"precision\": ", JsonNumber(m.precision), ", \"recall\": ", JsonNumber(m.recall),
      ", \"learned_places\": ", m.learned_places, "}");
}

std::string JsonCounts(const TraversalCounts& c) {
  return absl::StrCat("{\"traversal\": ", JsonString(c.traversal),
                      ", \"visit\": ", JsonString(c.learn ? "learn" : "revisit"),
                      ", \"detected\": ", c.detected, ", \"first_time\": ", c.first_time,
                      ", \"learned\": ", c.learned,
                      ", \"true_recognitions\": ", c.true_recognitions,
                      ", \"false_recognitions\": ", c.false_recognitions, "}");
}

std::vector<std::string> LocalisationCells(const LocalisationMetrics& m) {
  return {absl::StrCat(m.revisit_frames),
          absl::StrCat(m.with_counterpart),
          absl::StrCat(m.localised),
          absl::StrCat(m.correct),
          Ratio(m.precision),
          Ratio(m.recall),
          absl::StrCat(m.fine_localised),
          absl::StrCat(m.fine_correct),
          Ratio(m.fine_precision),
          Ratio(m.fine_recall),
          absl::StrCat(m.granularity.places),
          absl::StrFormat("%.2f", m.granularity.places_per_100_frames),
          absl::StrFormat("%.1f", m.granularity.median_frames_per_place)};
}

const std::vector<std::string> kLocalisationHeader = {
    "revisit frames",       "with counterpart", "localised",      "correct",
    "loc precision",        "loc recall",       "fine localised", "fine correct",
    "fine precision",       "fine recall",      "places (all)",   "places / 100 frames",
    "median frames / place"};

// The sweep tables' short form.
std::vector<std::string> ShortLocalisationCells(const LocalisationMetrics& m) {
  return {Ratio(m.precision), Ratio(m.recall), Ratio(m.fine_recall),
          absl::StrFormat("%.2f", m.granularity.places_per_100_frames)};
}
const std::vector<std::string> kShortLocalisationHeader = {"loc precision", "loc recall",
                                                           "fine recall", "places / 100 frames"};

std::string JsonLocalisation(const LocalisationMetrics& m) {
  const Granularity& g = m.granularity;
  return absl::StrCat(
      "{\"revisit_frames\": ", m.revisit_frames, ", \"with_counterpart\": ", m.with_counterpart,
      ", \"localised\": ", m.localised, ", \"correct\": ", m.correct,
      ", \"precision\": ", JsonNumber(m.precision), ", \"recall\": ", JsonNumber(m.recall),
      ", \"fine_localised\": ", m.fine_localised, ", \"fine_correct\": ", m.fine_correct,
      ", \"fine_precision\": ", JsonNumber(m.fine_precision),
      ", \"fine_recall\": ", JsonNumber(m.fine_recall), ", \"frames\": ", g.frames,
      ", \"places\": ", g.places,
      ", \"places_per_100_frames\": ", JsonNumber(g.places_per_100_frames),
      ", \"median_frames_per_place\": ", JsonNumber(g.median_frames_per_place), "}");
}

template <typename T, typename F>
std::string JsonArray(const std::vector<T>& items, F render, const char* indent) {
  std::string s = "[";
  for (size_t i = 0; i < items.size(); ++i) {
    absl::StrAppend(&s, i ? "," : "", "\n", indent, render(items[i]));
  }
  return s + (items.empty() ? "]" : absl::StrCat("\n", std::string(indent).substr(2), "]"));
}

std::string JsonRun(const PlaceRun& r) {
  return absl::StrCat(
      "{\"illumination\": ", JsonString(r.illumination), ", \"subplaces\": ", JsonBool(r.subplaces),
      ", \"tau_r\": ", JsonNumber(r.tau_r), ", \"all\": ", JsonPlaceMetrics(r.overall),
      ", \"per_revisit\": ", JsonArray(r.per_revisit, JsonPlaceMetrics, "        "),
      ", \"counts\": ", JsonArray(r.counts, JsonCounts, "        "),
      ", \"localisation\": ", JsonLocalisation(r.localisation), "}");
}

std::string FileStem(const std::string& name) {
  std::string out;
  for (char c : name) out += std::isalnum(static_cast<unsigned char>(c)) || c == '-' ? c : '_';
  return out;
}

std::vector<std::string> MetricsCells(const PlaceMetrics& m) {
  return {absl::StrCat(m.revisit_places),
          absl::StrCat(m.with_counterpart),
          absl::StrCat(m.recognitions),
          absl::StrCat(m.true_recognitions),
          absl::StrCat(m.false_recognitions),
          Ratio(m.precision),
          Ratio(m.recall),
          absl::StrCat(m.learned_places)};
}

const std::vector<std::string> kMetricsHeader = {
    "revisit places", "with counterpart", "recognitions", "true",
    "false",          "precision",        "recall",       "map places"};

std::vector<std::string> Concat(std::vector<std::string> a, const std::vector<std::string>& b) {
  a.insert(a.end(), b.begin(), b.end());
  return a;
}

std::string WriteText(const std::filesystem::path& path, const std::string& text) {
  std::ofstream out(path);
  out << text;
  out.flush();
  return out ? "" : path.string();
}

}  // namespace

std::vector<ReportTable> ReportTables(const EvaluationReport& report) {
  std::vector<ReportTable> tables;
  if (report.places_evaluated) {
    ReportTable t{"places",
                  absl::StrCat("Place recognition (", report.illumination, ", tau_r ",
                               Tau(report.tau_r), ", subplaces ", YesNo(report.subplaces), ")"),
                  Concat({"traversal"}, kMetricsHeader),
                  {}};
    t.rows.push_back(Concat({"all revisits"}, MetricsCells(report.places)));
    for (size_t i = 0; i < report.places_per_revisit.size() && report.revisit_names.size() > 1;
         ++i) {
      t.rows.push_back(
          Concat({report.revisit_names[i]}, MetricsCells(report.places_per_revisit[i])));
    }
    tables.push_back(std::move(t));

    ReportTable loc{
        "localisation",
        absl::StrCat("Frame-level localisation and granularity (fine: place of at most ",
                     report.max_fine_place_frames,
                     " frames of one traversal), with the reference systems"),
        Concat({"system", "traversal", "place precision", "place recall"}, kLocalisationHeader),
        {}};
    const std::string system = absl::StrCat(report.illumination, ", tau_r ", Tau(report.tau_r));
    loc.rows.push_back(Concat(
        {system, "all revisits", Ratio(report.places.precision), Ratio(report.places.recall)},
        LocalisationCells(report.localisation)));
    for (size_t i = 0;
         i < report.localisation_per_revisit.size() && report.revisit_names.size() > 1; ++i) {
      loc.rows.push_back(
          Concat({system, report.revisit_names[i], Ratio(report.places_per_revisit[i].precision),
                  Ratio(report.places_per_revisit[i].recall)},
                 LocalisationCells(report.localisation_per_revisit[i])));
    }
    // The other methods of --method all (their configured tau_r and subplace mode).
    for (size_t i = 1; i < report.by_method.size(); ++i) {
      const PlaceRun& r = report.by_method[i];
      loc.rows.push_back(
          Concat({absl::StrCat(r.illumination, ", tau_r ", Tau(r.tau_r)), "all revisits",
                  Ratio(r.overall.precision), Ratio(r.overall.recall)},
                 LocalisationCells(r.localisation)));
    }
    for (const ReferenceRow& r : report.references) {
      loc.rows.push_back(Concat({absl::StrCat("reference: ", r.name), "all revisits",
                                 Ratio(r.places.precision), Ratio(r.places.recall)},
                                LocalisationCells(r.localisation)));
    }
    tables.push_back(std::move(loc));

    ReportTable c{"counts",
                  "Learned / recognised / detected places per traversal (thesis Table 2.3)",
                  {"method", "subplaces", "tau_r", "traversal", "visit", "detected",
                   "first-time (no counterpart)", "learned", "recognised true", "recognised false"},
                  {}};
    for (const PlaceRun& r : report.by_method) {
      for (const TraversalCounts& k : r.counts) {
        c.rows.push_back({r.illumination, YesNo(r.subplaces), Tau(r.tau_r), k.traversal,
                          k.learn ? "learn" : "revisit", absl::StrCat(k.detected),
                          absl::StrCat(k.first_time), absl::StrCat(k.learned),
                          absl::StrCat(k.true_recognitions), absl::StrCat(k.false_recognitions)});
      }
    }
    tables.push_back(std::move(c));

    // The same counts in the thesis's own layout: one row per method, per
    // traversal "detected(first-time)", learned, "xT + yF".
    ReportTable compact{"table_2_3", "Thesis Table 2.3 layout", {"method"}, {}};
    for (const std::string& name : report.learn_names) {
      compact.header.push_back(absl::StrCat(name, " learned"));
      compact.header.push_back(absl::StrCat(name, " recognised"));
    }
    for (const std::string& name : report.revisit_names) {
      compact.header.push_back(absl::StrCat(name, " detected (first-time)"));
      compact.header.push_back(absl::StrCat(name, " learned"));
      compact.header.push_back(absl::StrCat(name, " recognised"));
    }
    for (const PlaceRun& r : report.by_method) {
      std::vector<std::string> row = {r.illumination};
      for (const TraversalCounts& k : r.counts) {
        if (!k.learn) row.push_back(absl::StrCat(k.detected, "(", k.first_time, ")"));
        row.push_back(absl::StrCat(k.learned));
        row.push_back(absl::StrCat(k.true_recognitions, "T + ", k.false_recognitions, "F"));
      }
      compact.rows.push_back(std::move(row));
    }
    if (!compact.rows.empty()) tables.push_back(std::move(compact));
  }
  if (!report.detection.empty()) {
    ReportTable t{"detection",
                  "Place detection against place labels (correct: covers >= 50 % of a "
                  "ground-truth place, at most 2x its frames)",
                  {"method", "traversal", "detected", "correct", "ground-truth places", "covered",
                   "precision", "recall"},
                  {}};
    for (const DetectionRow& d : report.detection) {
      const PlaceDetectionMetrics& m = d.metrics;
      t.rows.push_back({d.illumination, d.traversal, absl::StrCat(m.detected),
                        absl::StrCat(m.correct), absl::StrCat(m.ground_truth_places),
                        absl::StrCat(m.covered), Ratio(m.precision), Ratio(m.recall)});
    }
    tables.push_back(std::move(t));
  }
  if (!report.sweep.empty()) {
    ReportTable t{"tau_r",
                  "Place recognition per tau_r",
                  Concat(Concat({"method", "subplaces", "tau_r", "traversal"}, kMetricsHeader),
                         kShortLocalisationHeader),
                  {}};
    for (const PlaceRun& r : report.sweep) {
      const std::vector<std::string> key = {r.illumination, YesNo(r.subplaces), Tau(r.tau_r)};
      t.rows.push_back(Concat(Concat(Concat(key, {"all revisits"}), MetricsCells(r.overall)),
                              ShortLocalisationCells(r.localisation)));
      for (size_t i = 0; i < r.per_revisit.size() && report.revisit_names.size() > 1; ++i) {
        t.rows.push_back(
            Concat(Concat(Concat(key, {report.revisit_names[i]}), MetricsCells(r.per_revisit[i])),
                   std::vector<std::string>(kShortLocalisationHeader.size(), "")));
      }
    }
    tables.push_back(std::move(t));
  }
  ReportTable retrieval{
      "retrieval",
      absl::StrFormat("Frame retrieval (tolerance +-%d frames)", report.tolerance),
      {"method", "illumination", "sequence k", "query", "reference", "queries with match", "R@1",
       "R@5", "AUC-PR"},
      {}};
  for (const RetrievalRow& r : report.retrieval) {
    retrieval.rows.push_back(
        {r.method, r.illumination.empty() ? "-" : r.illumination, absl::StrCat(r.sequence_length),
         r.query, r.reference, absl::StrCat(r.metrics.queries_with_match),
         Ratio(r.metrics.recall_at_1), Ratio(r.metrics.recall_at_5), Ratio(r.metrics.auc_pr)});
  }
  if (!retrieval.rows.empty()) tables.push_back(std::move(retrieval));
  ReportTable timing{"timing",
                     "Time measured in this run (ms)",
                     {"method", "frames", "descriptor ms/frame mean", "descriptor ms/frame p50",
                      "detector ms/frame mean", "detector ms/frame p50", "places",
                      "memory ms/place mean", "memory ms/place p50", "decision ms/frame"},
                     {}};
  for (const TimingRow& r : report.timing) {
    timing.rows.push_back({r.illumination, absl::StrCat(r.frames), Ms(r.descriptor_ms_mean),
                           Ms(r.descriptor_ms_p50), Ms(r.detector_ms_mean), Ms(r.detector_ms_p50),
                           absl::StrCat(r.places), Ms(r.memory_ms_mean), Ms(r.memory_ms_p50),
                           Ms(r.decision_ms_per_frame)});
  }
  if (!timing.rows.empty()) tables.push_back(std::move(timing));
  return tables;
}

std::string TableToMarkdown(const ReportTable& table) {
  std::string out = absl::StrCat("| ", absl::StrJoin(table.header, " | "), " |\n|");
  for (size_t i = 0; i < table.header.size(); ++i) out += "---|";
  out += "\n";
  for (const auto& row : table.rows) absl::StrAppend(&out, "| ", absl::StrJoin(row, " | "), " |\n");
  return out;
}

std::string TableToCsv(const ReportTable& table) {
  auto field = [](const std::string& f) {
    if (f.find_first_of(",\"\n") == std::string::npos) return f;
    std::string quoted = "\"";
    for (char c : f) quoted += c == '"' ? std::string("\"\"") : std::string(1, c);
    return quoted + "\"";
  };
  auto line = [&](const std::vector<std::string>& cells) {
    std::vector<std::string> out;
    for (const auto& c : cells) out.push_back(field(c));
    return absl::StrJoin(out, ",") + "\n";
  };
  std::string out = line(table.header);
  for (const auto& row : table.rows) out += line(row);
  return out;
}

std::string ReportToJson(const EvaluationReport& report) {
  const PlaceMetrics& m = report.places;
  const LocalisationMetrics& l = report.localisation;
  const double r1 = report.retrieval.empty() ? NAN : report.retrieval.front().metrics.recall_at_1;
  const std::string r1_row = report.retrieval.empty() ? "" : report.retrieval.front().method;
  const bool places = report.places_evaluated;
  auto place_figure = [&](double x) { return places ? JsonNumber(x) : std::string("null"); };
  std::ostringstream o;
  o << "{\n";
  o << "  \"precision\": " << place_figure(m.precision) << ",\n";
  o << "  \"recall\": " << place_figure(m.recall) << ",\n";
  o << "  \"localisation_precision\": " << place_figure(l.precision) << ",\n";
  o << "  \"localisation_recall\": " << place_figure(l.recall) << ",\n";
  o << "  \"fine_localisation_precision\": " << place_figure(l.fine_precision) << ",\n";
  o << "  \"fine_localisation_recall\": " << place_figure(l.fine_recall) << ",\n";
  o << "  \"places_per_100_frames\": " << place_figure(l.granularity.places_per_100_frames)
    << ",\n";
  o << "  \"median_frames_per_place\": " << place_figure(l.granularity.median_frames_per_place)
    << ",\n";
  o << "  \"recall_at_1\": " << JsonNumber(r1) << ",\n";
  o << "  \"recall_at_1_row\": " << JsonString(r1_row) << ",\n";
  o << "  \"max_fine_place_frames\": " << report.max_fine_place_frames << ",\n";
  o << "  \"tolerance\": " << report.tolerance << ",\n";
  o << "  \"illumination\": " << JsonString(report.illumination) << ",\n";
  o << "  \"tau_r\": " << JsonNumber(report.tau_r) << ",\n";
  o << "  \"subplaces\": " << JsonBool(report.subplaces) << ",\n";
  o << "  \"learn\": " << JsonNames(report.learn_names) << ",\n";
  o << "  \"revisit\": " << JsonNames(report.revisit_names) << ",\n";
  o << "  \"places\": " << JsonPlaceMetrics(m) << ",\n";
  o << "  \"places_per_revisit\": "
    << JsonArray(report.places_per_revisit, JsonPlaceMetrics, "    ") << ",\n";
  o << "  \"counts\": " << JsonArray(report.counts, JsonCounts, "    ") << ",\n";
  o << "  \"localisation\": " << JsonLocalisation(l) << ",\n";
  o << "  \"localisation_per_revisit\": "
    << JsonArray(report.localisation_per_revisit, JsonLocalisation, "    ") << ",\n";
  o << "  \"references\": "
    << JsonArray(
           report.references,
           [](const ReferenceRow& r) {
             return absl::StrCat("{\"name\": ", JsonString(r.name),
                                 ", \"segment_frames\": ", r.segment_frames,
                                 ", \"places\": ", JsonPlaceMetrics(r.places),
                                 ", \"localisation\": ", JsonLocalisation(r.localisation), "}");
           },
           "    ")
    << ",\n";
  o << "  \"detection\": "
    << JsonArray(
           report.detection,
           [](const DetectionRow& d) {
             const PlaceDetectionMetrics& x = d.metrics;
             return absl::StrCat(
                 "{\"illumination\": ", JsonString(d.illumination),
                 ", \"traversal\": ", JsonString(d.traversal), ", \"detected\": ", x.detected,
                 ", \"correct\": ", x.correct, ", \"ground_truth_places\": ", x.ground_truth_places,
                 ", \"covered\": ", x.covered, ", \"precision\": ", JsonNumber(x.precision),
                 ", \"recall\": ", JsonNumber(x.recall), "}");
           },
           "    ")
    << ",\n";
  o << "  \"tau_r_sweep\": " << JsonArray(report.sweep, JsonRun, "    ") << ",\n";
  o << "  \"by_method\": " << JsonArray(report.by_method, JsonRun, "    ") << ",\n";
  o << "  \"timing\": "
    << JsonArray(
           report.timing,
           [](const TimingRow& t) {
             return absl::StrCat(
                 "{\"illumination\": ", JsonString(t.illumination), ", \"frames\": ", t.frames,
                 ", \"descriptor_ms_mean\": ", JsonNumber(t.descriptor_ms_mean),
                 ", \"descriptor_ms_p50\": ", JsonNumber(t.descriptor_ms_p50),
                 ", \"detector_ms_mean\": ", JsonNumber(t.detector_ms_mean),
                 ", \"detector_ms_p50\": ", JsonNumber(t.detector_ms_p50),
                 ", \"places\": ", t.places,
                 ", \"memory_ms_per_place_mean\": ", JsonNumber(t.memory_ms_mean),
                 ", \"memory_ms_per_place_p50\": ", JsonNumber(t.memory_ms_p50),
                 ", \"decision_ms_per_frame\": ", JsonNumber(t.decision_ms_per_frame), "}");
           },
           "    ")
    << ",\n";
  o << "  \"retrieval\": "
    << JsonArray(
           report.retrieval,
           [](const RetrievalRow& r) {
             return absl::StrCat("{\"method\": ", JsonString(r.method),
                                 ", \"illumination\": ", JsonString(r.illumination),
                                 ", \"query\": ", JsonString(r.query),
                                 ", \"reference\": ", JsonString(r.reference),
                                 ", \"recall_at_1\": ", JsonNumber(r.metrics.recall_at_1),
                                 ", \"recall_at_5\": ", JsonNumber(r.metrics.recall_at_5),
                                 ", \"auc_pr\": ", JsonNumber(r.metrics.auc_pr),
                                 ", \"sequence_length\": ", r.sequence_length,
                                 ", \"queries_with_match\": ", r.metrics.queries_with_match, "}");
           },
           "    ")
    << ",\n";
  o << "  \"decisions\": "
    << JsonArray(
           report.decisions,
           [](const PlaceDecisionRecord& d) {
             return absl::StrCat(
                 "{\"traversal\": ", d.traversal,
                 ", \"first_frame\": ", d.frames.empty() ? -1 : d.frames.front(),
                 ", \"last_frame\": ", d.frames.empty() ? -1 : d.frames.back(),
                 ", \"frames\": ", d.frames.size(), ", \"recognized\": ", JsonBool(d.recognized),
                 ", \"place_id\": ", d.place_id, ", \"score\": ", JsonNumber(d.score),
                 ", \"has_counterpart\": ", JsonBool(d.has_counterpart),
                 ", \"correct\": ", JsonBool(d.correct), "}");
           },
           "    ")
    << "\n}\n";
  return o.str();
}

std::string ReportToMarkdown(const EvaluationReport& report) {
  std::string out;
  for (const ReportTable& t : ReportTables(report)) {
    absl::StrAppend(&out, "### ", t.title, "\n\n", TableToMarkdown(t), "\n");
  }
  absl::StrAppend(&out, absl::StrFormat("Tolerance: +-%d frames.\n", report.tolerance));
  return out;
}

absl::Status WriteReportFiles(const EvaluationReport& report, const std::string& dir) {
  std::error_code ec;
  std::filesystem::create_directories(dir, ec);
  if (ec) {
    return absl::InvalidArgumentError(
        absl::StrCat("cannot create output folder ", dir, ": ", ec.message()));
  }
  const std::filesystem::path root(dir);
  std::vector<std::string> failed;
  auto write = [&](const std::string& name, const std::string& text) {
    if (std::string f = WriteText(root / name, text); !f.empty()) failed.push_back(f);
  };
  write("report.md", ReportToMarkdown(report));
  write("report.json", ReportToJson(report));
  for (const ReportTable& t : ReportTables(report)) write(t.name + ".csv", TableToCsv(t));
  if (!failed.empty()) {
    return absl::InternalError(absl::StrCat("cannot write ", absl::StrJoin(failed, ", ")));
  }
  for (const std::string& query : report.revisit_names) {
    std::vector<PrCurve> curves;
    std::string reference;
    for (const RetrievalRow& r : report.retrieval) {
      if (r.query != query) continue;
      reference = r.reference;
      curves.push_back(
          {r.illumination.empty() ? r.method : absl::StrCat(r.method, " (", r.illumination, ")"),
           r.metrics.pr_curve});
    }
    if (curves.empty()) continue;
    const std::string title = absl::StrFormat("Frame retrieval PR: %s vs %s (+-%d frames)", query,
                                              reference, report.tolerance);
    if (absl::Status s = WritePrecisionRecallPlot(
            curves, title, (root / ("pr_" + FileStem(query) + ".png")).string());
        !s.ok()) {
      return s;
    }
  }
  return absl::OkStatus();
}

}  // namespace topos::bench
