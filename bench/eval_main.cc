// topos-eval: replays traversals through the core pipeline into one map and
// scores place detection, place recognition and frame retrieval
// (bench/lib/evaluation.h and the headers it names have the rules).
//
//   topos-eval --learn DIR [--labels CSV] [--learn DIR...] --revisit DIR [--labels CSV]
//              [--revisit DIR...] (--gt CSV | --gt-by-index) [--tolerance K]
//              [--method NAME|all] [--no-subplaces] [--tau-r X] [--tau-r-sweep]
//              [--no-tau-r-sweep] [--config thesis|default|FILE]
//              [--baselines thumbnail,orb|none] [--retrieval-only] [--json] [--out DIR]
//              [--descriptor-normalisation none|zscore] [--server ADDR [--server-map ID]]
//
// --server ADDR replays the traversals through a running topos-server
// instead (bench/lib/server_replay.h): place-level figures only, on a new map
// --server-map ID (default eval-<unix time>-<pid>) configured from --config,
// --method and --tau-r.
//
// Place labels: DIR/labels.csv (as topos-sim writes it) is read when it
// exists; --labels CSV right after a --learn/--revisit gives that traversal's
// labels explicitly. Labelled traversals get place-detection precision/recall.
//
// Tables: place recognition for tau_r in {1.0, 1.2, 1.4, 1.6, 1.8}, with and
// without subplaces (--tau-r-sweep, the default). --tau-r X sets the
// configured tau_r (the headline figures) and, unless --tau-r-sweep is also
// given, reduces the tables to X; --no-tau-r-sweep keeps only the configured
// value. --method all adds every illumination method to the tables (the
// configured method, from --config, stays the headline).
//
// --out DIR writes report.md, report.json, one CSV per table and pr_<query>.png
// precision-recall plots; stdout still gets the Markdown (or --json).
//
// --descriptor-normalisation zscore adds retrieval rows with descriptors
// standardised per dimension on the first learn traversal (bubble_z_*; see
// EvaluationConfig::zscore_rows); the place pipeline is unchanged.
// --retrieval-only skips the place pipeline (frame-level retrieval only).
//
// --config FILE reads a text-format topos.v1.MapConfig (unset fields take
// the server's defaults); --method and --tau-r then override it.
#include <unistd.h>

#include <cstdio>
#include <ctime>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include "absl/status/status.h"
#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_split.h"
#include "bench/lib/evaluation.h"
#include "bench/lib/evaluation_report.h"
#include "bench/lib/server_replay.h"
#include "core/allocator_tuning.h"
#include "core/illumination.h"
#include "google/protobuf/text_format.h"
#include "server/map_settings.h"
#include "topos/v1/map.pb.h"

namespace {

constexpr char kUsage[] =
    "usage: topos-eval --learn DIR [--labels CSV] [--learn DIR...]\n"
    "                  --revisit DIR [--labels CSV] [--revisit DIR...]\n"
    "                  (--gt CSV | --gt-by-index) [--tolerance K] [--method NAME|all]\n"
    "                  [--no-subplaces] [--tau-r X] [--tau-r-sweep] [--no-tau-r-sweep]\n"
    "                  [--config thesis|default|FILE] [--baselines thumbnail,orb|none]\n"
    "                  [--retrieval-only] [--json] [--out DIR]\n"
    "                  [--descriptor-normalisation none|zscore]\n"
    "                  [--server ADDR [--server-map ID]]\n";

struct Args {
  std::vector<std::string> learn, revisit;
  // Explicit labels CSV per traversal ("" = DIR/labels.csv if present).
  std::vector<std::string> learn_labels, revisit_labels;
  bool last_was_learn = false;  // which list --labels applies to
  std::string gt_csv;
  bool gt_by_index = false;
  int tolerance = 2;
  std::string method;
  bool no_subplaces = false;
  bool have_tau_r = false;
  double tau_r = 0;
  std::string config = "default";
  std::string baselines = "thumbnail,orb";
  bool json = false;
  bool retrieval_only = false;
  bool zscore = false;
  // 1: --tau-r-sweep, 0: --no-tau-r-sweep, -1: not given.
  int tau_r_sweep = -1;
  std::string out_dir;
  std::string server, server_map;
};

absl::Status Parse(int argc, char** argv, Args* a) {
  for (int i = 1; i < argc; ++i) {
    const std::string flag = argv[i];
    if (flag == "--help" || flag == "-h") return absl::CancelledError("help");
    if (flag == "--gt-by-index") {
      a->gt_by_index = true;
      continue;
    }
    if (flag == "--no-subplaces") {
      a->no_subplaces = true;
      continue;
    }
    if (flag == "--json") {
      a->json = true;
      continue;
    }
    if (flag == "--retrieval-only") {
      a->retrieval_only = true;
      continue;
    }
    if (flag == "--tau-r-sweep" || flag == "--no-tau-r-sweep") {
      a->tau_r_sweep = flag == "--tau-r-sweep" ? 1 : 0;
      continue;
    }
    if (i + 1 >= argc) return absl::InvalidArgumentError(absl::StrCat(flag, " needs a value"));
    const std::string value = argv[++i];
    if (flag == "--learn") {
      a->learn.push_back(value);
      a->learn_labels.emplace_back();
      a->last_was_learn = true;
    } else if (flag == "--revisit") {
      a->revisit.push_back(value);
      a->revisit_labels.emplace_back();
      a->last_was_learn = false;
    } else if (flag == "--labels") {
      std::vector<std::string>& labels = a->last_was_learn ? a->learn_labels : a->revisit_labels;
      if (labels.empty()) {
        return absl::InvalidArgumentError("--labels must follow the --learn/--revisit it labels");
      }
      labels.back() = value;
    } else if (flag == "--out") {
      a->out_dir = value;
    } else if (flag == "--server") {
      a->server = value;
    } else if (flag == "--server-map") {
      a->server_map = value;
    } else if (flag == "--gt") {
      a->gt_csv = value;
    } else if (flag == "--tolerance") {
      if (!absl::SimpleAtoi(value, &a->tolerance) || a->tolerance < 0) {
        return absl::InvalidArgumentError("--tolerance must be an integer >= 0");
      }
    } else if (flag == "--method") {
      a->method = value;
    } else if (flag == "--tau-r") {
      if (!absl::SimpleAtod(value, &a->tau_r)) {
        return absl::InvalidArgumentError("--tau-r must be a number");
      }
      a->have_tau_r = true;
    } else if (flag == "--config") {
      a->config = value;
    } else if (flag == "--descriptor-normalisation") {
      if (value != "none" && value != "zscore") {
        return absl::InvalidArgumentError("--descriptor-normalisation must be none or zscore");
      }
      a->zscore = value == "zscore";
    } else if (flag == "--baselines") {
      a->baselines = value;
    } else {
      return absl::InvalidArgumentError(absl::StrCat("unknown flag ", flag));
    }
  }
  if (a->learn.empty()) return absl::InvalidArgumentError("--learn is required");
  if (a->revisit.empty()) return absl::InvalidArgumentError("--revisit is required");
  if (a->gt_by_index == !a->gt_csv.empty()) {
    return absl::InvalidArgumentError("give exactly one of --gt CSV and --gt-by-index");
  }
  if (a->server.empty() && !a->server_map.empty()) {
    return absl::InvalidArgumentError("--server-map needs --server");
  }
  if (!a->server.empty()) {
    if (a->no_subplaces || a->method == "all" || a->tau_r_sweep == 1 || a->retrieval_only ||
        a->zscore) {
      return absl::InvalidArgumentError(
          "--server replays the map's own pipeline: --no-subplaces, --method all, --tau-r-sweep, "
          "--retrieval-only and --descriptor-normalisation do not apply");
    }
  }
  return absl::OkStatus();
}

absl::StatusOr<std::string> ReadFile(const std::string& path, const char* what) {
  std::ifstream in(path);
  if (!in) return absl::InvalidArgumentError(absl::StrCat("cannot read ", what, " ", path));
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

absl::StatusOr<topos::bench::EvaluationConfig> MakeConfig(const Args& a) {
  topos::bench::EvaluationConfig config;
  if (a.config == "thesis") {
    config = topos::bench::ThesisConfig();
  } else if (a.config == "default") {
    config = topos::bench::DefaultConfig();
  } else {
    absl::StatusOr<std::string> text = ReadFile(a.config, "--config");
    if (!text.ok()) return text.status();
    topos::v1::MapConfig map_config;
    if (!google::protobuf::TextFormat::ParseFromString(*text, &map_config)) {
      return absl::InvalidArgumentError("--config: not a text-format topos.v1.MapConfig");
    }
    absl::StatusOr<topos::server::MapSettings> settings =
        topos::server::ResolveMapConfig(map_config);
    if (!settings.ok()) return settings.status();
    config.descriptor = settings->descriptor;
    config.detector = settings->detector;
    config.memory = settings->memory;
  }
  if (a.method == "all") {
    for (int m = 0; m <= static_cast<int>(topos::IlluminationMethod::kAdaptiveGamma); ++m) {
      config.methods.push_back(static_cast<topos::IlluminationMethod>(m));
    }
  } else if (!a.method.empty()) {
    absl::StatusOr<topos::IlluminationMethod> m = topos::ParseIlluminationMethod(a.method);
    if (!m.ok()) return m.status();
    config.descriptor.illumination.method = *m;
  }
  if (a.have_tau_r) config.memory.recognition_threshold = a.tau_r;
  if (a.tau_r_sweep == 0 || (a.have_tau_r && a.tau_r_sweep != 1)) config.tau_r_sweep.clear();
  config.subplaces = !a.no_subplaces;
  config.places = !a.retrieval_only;
  config.tolerance = a.tolerance;
  config.zscore_rows = a.zscore;
  config.baselines.clear();
  if (a.baselines != "none") {
    for (absl::string_view b : absl::StrSplit(a.baselines, ',', absl::SkipEmpty())) {
      config.baselines.emplace_back(b);
    }
  }
  return config;
}

absl::Status Run(const Args& a) {
  absl::StatusOr<topos::bench::EvaluationConfig> config = MakeConfig(a);
  if (!config.ok()) return config.status();
  std::vector<topos::bench::Traversal> learn, revisit;
  auto load = [](const std::vector<std::string>& dirs, const std::vector<std::string>& labels,
                 std::vector<topos::bench::Traversal>* out) -> absl::Status {
    for (size_t i = 0; i < dirs.size(); ++i) {
      absl::StatusOr<topos::bench::Traversal> t = topos::bench::LoadTraversal(dirs[i]);
      if (!t.ok()) return t.status();
      if (!labels[i].empty()) {
        if (absl::Status s = topos::bench::LoadPlaceLabels(labels[i], &*t); !s.ok()) return s;
      }
      out->push_back(std::move(*t));
    }
    return absl::OkStatus();
  };
  if (absl::Status s = load(a.learn, a.learn_labels, &learn); !s.ok()) return s;
  if (absl::Status s = load(a.revisit, a.revisit_labels, &revisit); !s.ok()) return s;
  std::vector<topos::bench::Traversal> all = learn;
  all.insert(all.end(), revisit.begin(), revisit.end());
  absl::StatusOr<topos::bench::CorrespondenceTable> table = [&]() {
    if (a.gt_by_index) {
      std::vector<int> sizes;
      for (const auto& t : all) sizes.push_back(t.size());
      return absl::StatusOr<topos::bench::CorrespondenceTable>(
          topos::bench::CorrespondenceTable::ByIndex(sizes));
    }
    absl::StatusOr<std::string> text = ReadFile(a.gt_csv, "--gt");
    if (!text.ok()) return absl::StatusOr<topos::bench::CorrespondenceTable>(text.status());
    return topos::bench::CorrespondenceTable::FromCsv(*text, all);
  }();
  if (!table.ok()) return table.status();
  absl::StatusOr<topos::bench::EvaluationReport> report;
  if (a.server.empty()) {
    report = topos::bench::RunEvaluation(learn, revisit, *table, *config);
  } else {
    topos::bench::ServerReplayOptions server;
    server.target = a.server;
    server.map_id = a.server_map.empty()
                        ? absl::StrCat("eval-", static_cast<int64_t>(std::time(nullptr)), "-",
                                       static_cast<int64_t>(getpid()))
                        : a.server_map;
    // Every setting explicit, so the map runs exactly the configured pipeline
    // (including --method / --tau-r overrides of a --config FILE).
    server.config = topos::server::ResolvedConfig(
        topos::server::MapSettings{config->descriptor, config->detector, config->memory});
    server.illumination =
        std::string(topos::IlluminationMethodName(config->descriptor.illumination.method));
    server.tau_r = config->memory.recognition_threshold;
    server.subplaces = true;
    report = topos::bench::RunServerEvaluation(learn, revisit, *table, a.tolerance, server);
  }
  if (!report.ok()) return report.status();
  if (!a.out_dir.empty()) {
    if (absl::Status s = topos::bench::WriteReportFiles(*report, a.out_dir); !s.ok()) return s;
  }
  const std::string out =
      a.json ? topos::bench::ReportToJson(*report) : topos::bench::ReportToMarkdown(*report);
  std::fputs(out.c_str(), stdout);
  return absl::OkStatus();
}

}  // namespace

int main(int argc, char** argv) {
  topos::TuneAllocatorForFrames();
  Args args;
  if (absl::Status s = Parse(argc, argv, &args); !s.ok()) {
    if (absl::IsCancelled(s)) {
      std::fputs(kUsage, stdout);
      return 0;
    }
    std::fprintf(stderr, "topos-eval: %s\n%s", std::string(s.message()).c_str(), kUsage);
    return 2;
  }
  if (absl::Status s = Run(args); !s.ok()) {
    std::fprintf(stderr, "topos-eval: %s\n", std::string(s.message()).c_str());
    return 1;
  }
  return 0;
}
