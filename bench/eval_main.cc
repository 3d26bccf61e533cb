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
//              [--max-fine-place-frames N] [--reference-segments N[,N...]]
//              [--sequence K[,K...]] [--threads N]
//
// Localisation (bench/lib/localisation_metrics.h): a place of more than
// --max-fine-place-frames frames (default 50) does not localise finely; the
// reference rows are "one place per traversal" and "fixed segments of N
// frames" for each --reference-segments N (default 10). --sequence K adds
// SeqSLAM-style sequence rows over the last K frames (retrieval_rows.h) for
// the headline retrieval row and the thumbnail (default K = 20, chosen on
// the validation pairs; --sequence 0: none). --threads N describes N
// frames at once (the timing table then includes their contention).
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
//
// Suite mode (bench/lib/suite.h, suite_runner.h) instead of --learn/--revisit:
//
//   topos-eval --suite validation|report|quick|all [--manifest FILE]
//              [--data DIR] [--cache-dir DIR] [--pair NAME[,NAME...]]
//              [--sweep PARAM=V[,V...]] [--config ...] [--method NAME]
//              [--tau-r X] [--sequence K[,K...]] [--threads N] [--out DIR]
//
// runs every selected pair of the manifest (default bench/suite/issue9.suite)
// in this process and prints one table per group of pairs with the pooled
// rows; descriptors are cached in --cache-dir (default build/eval-cache) and
// verified on use. --sweep runs the suite once per value of one detector or
// memory setting and prints (and writes, with --out) one CSV row per value
// and group. --out DIR writes suite_pairs.csv, suite_groups.csv,
// suite_retrieval.csv and suite.md (or sweep_<PARAM>.csv).
//
// Arguments are parsed with CLI11; --help lists every flag.
#include <unistd.h>

#include <cstdio>
#include <ctime>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include "CLI/CLI.hpp"
#include "absl/status/status.h"
#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_split.h"
#include "base/allocator_tuning.h"
#include "bench/lib/evaluation.h"
#include "bench/lib/evaluation_report.h"
#include "bench/lib/server_replay.h"
#include "bench/lib/suite.h"
#include "bench/lib/suite_runner.h"
#include "core/illumination.h"
#include "core/map_config.h"
#include "google/protobuf/text_format.h"
#include "topos/v1/map.pb.h"

namespace {

struct Args {
  std::vector<std::string> learn, revisit;
  // Explicit labels CSV per traversal ("" = DIR/labels.csv if present).
  std::vector<std::string> learn_labels, revisit_labels;
  std::string gt_csv;
  bool gt_by_index = false;
  int tolerance = 2;
  std::string method;
  bool no_subplaces = false;
  bool have_tau_r = false;
  double tau_r = 0;
  std::string config = "default";
  std::string baselines = "thumbnail,orb";
  bool have_baselines = false;
  bool json = false;
  bool retrieval_only = false;
  bool zscore = false;
  // 1: --tau-r-sweep, 0: --no-tau-r-sweep, -1: not given.
  int tau_r_sweep = -1;
  std::string out_dir;
  std::string server, server_map;
  topos::client::ChannelSecurity server_security;  // --tls-ca etc., with --server
  int max_fine_place_frames = topos::bench::kDefaultMaxFinePlaceFrames;
  std::vector<int> reference_segments = {10};
  // k = 20 chosen on the validation pairs (EVALUATION.md, "Sequence context").
  std::vector<int> sequence_lengths = {20};
  int threads = 1;
  // Suite mode.
  std::string suite, manifest = "bench/suite/issue9.suite", data_dir = TOPOS_DATA_DIR,
                     cache_dir = "build/eval-cache", sweep;
  std::vector<std::string> settings;  // --set PARAM=V, applied before --sweep
  std::vector<std::string> pair_names;
};

struct UsageError {
  std::string message;
};

// Parses argv into `a`. Returns 0 to go on, or the exit code (help: 0 after
// printing it; a usage error: 2 after printing the message and usage).
int Parse(int argc, char** argv, Args* a) {
  CLI::App app{
      "topos-eval: replays traversals through the core pipeline into one map and scores "
      "place detection, place recognition, frame localisation and frame retrieval "
      "(bench/lib/evaluation.h)."};
  app.get_formatter()->column_width(36);
  CLI::Option* learn =
      app.add_option("--learn", a->learn, "a traversal folder to learn (repeatable)")
          ->allow_extra_args(false);
  CLI::Option* revisit =
      app.add_option("--revisit", a->revisit, "a traversal folder to revisit (repeatable)")
          ->allow_extra_args(false);
  std::vector<std::string> labels;
  CLI::Option* labels_opt =
      app.add_option("--labels", labels, "place labels CSV of the --learn/--revisit just before it")
          ->allow_extra_args(false);
  app.add_option("--gt", a->gt_csv, "frame correspondence CSV");
  app.add_flag("--gt-by-index", a->gt_by_index, "frame i of every traversal is the same spot");
  app.add_option("--tolerance", a->tolerance, "frames of tolerance (default 2)")
      ->check(CLI::NonNegativeNumber);
  app.add_option("--method", a->method, "illumination method, or 'all' for the per-method tables");
  app.add_flag("--no-subplaces", a->no_subplaces, "one subplace per place");
  CLI::Option* tau_r = app.add_option("--tau-r", a->tau_r, "recognition threshold (headline)");
  bool sweep_on_flag = false, sweep_off_flag = false;
  CLI::Option* sweep_on =
      app.add_flag("--tau-r-sweep", sweep_on_flag, "tables over tau_r in {1.0..1.8}");
  CLI::Option* sweep_off =
      app.add_flag("--no-tau-r-sweep", sweep_off_flag, "only the configured tau_r");
  sweep_on->excludes(sweep_off);
  app.add_option("--config", a->config, "thesis | default | a text-format MapConfig FILE");
  CLI::Option* baselines =
      app.add_option("--baselines", a->baselines, "thumbnail,orb | none (default thumbnail,orb)");
  app.add_flag("--retrieval-only", a->retrieval_only, "frame-level retrieval only");
  app.add_flag("--json", a->json, "print the JSON report instead of Markdown");
  app.add_option("--out", a->out_dir, "write report files (or suite CSVs) into DIR");
  std::string normalisation = "none";
  app.add_option("--descriptor-normalisation", normalisation, "none | zscore rows")
      ->check(CLI::IsMember({"none", "zscore"}));
  CLI::Option* server = app.add_option("--server", a->server, "replay through a running server");
  app.add_option("--server-map", a->server_map, "map id for --server")->needs(server);
  app.add_option("--tls-ca", a->server_security.tls_ca, "--server over TLS: the server's CA (PEM)")
      ->needs(server)
      ->check(CLI::ExistingFile);
  app.add_option("--tls-cert", a->server_security.tls_cert, "client certificate (PEM), mutual TLS")
      ->needs(server)
      ->check(CLI::ExistingFile);
  app.add_option("--tls-key", a->server_security.tls_key, "key of --tls-cert (PEM)")
      ->needs(server)
      ->check(CLI::ExistingFile);
  app.add_option("--token-file", a->server_security.token_file,
                 "bearer token for --server (first line; else $TOPOS_TOKEN)")
      ->needs(server)
      ->check(CLI::ExistingFile);
  app.add_option("--max-fine-place-frames", a->max_fine_place_frames,
                 "largest place that localises finely (default 50)")
      ->check(CLI::PositiveNumber);
  app.add_option("--reference-segments", a->reference_segments,
                 "fixed-segment reference lengths N[,N...] (default 10)")
      ->delimiter(',')
      ->check(CLI::PositiveNumber);
  app.add_option("--sequence", a->sequence_lengths,
                 "sequence-context rows K[,K...] (default 20; 0: none)")
      ->delimiter(',')
      ->check(CLI::Range(0, 1000));
  app.add_option("--threads", a->threads, "frames described at once (default 1)")
      ->check(CLI::PositiveNumber);
  CLI::Option* suite =
      app.add_option("--suite", a->suite, "run a suite: validation | report | quick | all")
          ->check(CLI::IsMember({"validation", "report", "quick", "all"}));
  app.add_option("--manifest", a->manifest, "suite manifest (default bench/suite/issue9.suite)")
      ->needs(suite);
  app.add_option("--data", a->data_dir, "data folder of the manifest's folders")->needs(suite);
  app.add_option("--cache-dir", a->cache_dir, "descriptor cache (default build/eval-cache; '' off)")
      ->needs(suite);
  app.add_option("--pair", a->pair_names, "only these pairs NAME[,NAME...]")
      ->delimiter(',')
      ->needs(suite);
  app.add_option("--sweep", a->sweep, "sweep one setting: PARAM=V[,V...]")->needs(suite);
  app.add_option("--set", a->settings, "fixed settings under the sweep: PARAM=V[,PARAM=V...]")
      ->delimiter(',')
      ->needs(suite);
  try {
    app.parse(argc, argv);
    a->have_tau_r = tau_r->count() > 0;
    a->have_baselines = baselines->count() > 0;
    a->tau_r_sweep = sweep_on->count() ? 1 : sweep_off->count() ? 0 : -1;
    a->zscore = normalisation == "zscore";
    // --labels belongs to the --learn/--revisit given just before it.
    a->learn_labels.assign(a->learn.size(), "");
    a->revisit_labels.assign(a->revisit.size(), "");
    size_t l = 0, r = 0, k = 0;
    std::string* last = nullptr;
    for (const CLI::Option* op : app.parse_order()) {
      if (op == learn) {
        last = &a->learn_labels[l++];
      } else if (op == revisit) {
        last = &a->revisit_labels[r++];
      } else if (op == labels_opt) {
        if (last == nullptr)
          throw UsageError{"--labels must follow the --learn/--revisit it labels"};
        *last = labels[k++];
      }
    }
    if (a->suite.empty()) {
      if (a->learn.empty()) throw UsageError{"--learn is required (or --suite)"};
      if (a->revisit.empty()) throw UsageError{"--revisit is required (or --suite)"};
      if (a->gt_by_index == !a->gt_csv.empty()) {
        throw UsageError{"give exactly one of --gt CSV and --gt-by-index"};
      }
    } else if (!a->learn.empty() || !a->revisit.empty() || !a->gt_csv.empty() || a->gt_by_index ||
               !a->server.empty()) {
      throw UsageError{
          "--suite takes its traversals and ground truth from the manifest: "
          "--learn, --revisit, --gt, --gt-by-index and --server do not apply"};
    }
    if (!a->server.empty() && (a->no_subplaces || a->method == "all" || a->tau_r_sweep == 1 ||
                               a->retrieval_only || a->zscore)) {
      throw UsageError{
          "--server replays the map's own pipeline: --no-subplaces, --method all, --tau-r-sweep, "
          "--retrieval-only and --descriptor-normalisation do not apply"};
    }
  } catch (const CLI::CallForHelp&) {
    std::fputs(app.help().c_str(), stdout);
    return 0;
  } catch (const CLI::ParseError& e) {
    std::fprintf(stderr, "topos-eval: %s\n%s", e.what(), app.help().c_str());
    return 2;
  } catch (const UsageError& e) {
    std::fprintf(stderr, "topos-eval: %s\n%s", e.message.c_str(), app.help().c_str());
    return 2;
  }
  return -1;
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
    absl::StatusOr<topos::PipelineOptions> settings = topos::ResolveMapConfig(map_config);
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
  config.max_fine_place_frames = a.max_fine_place_frames;
  config.reference_segment_frames = a.reference_segments;
  config.sequence_lengths.clear();
  for (int k : a.sequence_lengths) {
    if (k >= 2) config.sequence_lengths.push_back(k);
  }
  config.threads = a.threads;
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
    server.security = a.server_security;
    server.map_id = a.server_map.empty()
                        ? absl::StrCat("eval-", static_cast<int64_t>(std::time(nullptr)), "-",
                                       static_cast<int64_t>(getpid()))
                        : a.server_map;
    // Every setting explicit, so the map runs exactly the configured pipeline
    // (including --method / --tau-r overrides of a --config FILE).
    server.config = topos::ResolvedConfig(
        topos::PipelineOptions{config->descriptor, config->detector, config->memory});
    server.illumination =
        std::string(topos::IlluminationMethodName(config->descriptor.illumination.method));
    server.tau_r = config->memory.recognition_threshold;
    server.subplaces = true;
    server.max_fine_place_frames = config->max_fine_place_frames;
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

void Progress(const std::string& line) { std::fprintf(stderr, "%s\n", line.c_str()); }

// --suite: the manifest's pairs in this process, one table per group.
absl::Status RunSuiteMode(const Args& a) {
  absl::StatusOr<topos::bench::EvaluationConfig> config = MakeConfig(a);
  if (!config.ok()) return config.status();
  // A suite run is about the configured pipeline: no per-method tables or
  // tau_r / subplace sweeps (use --sweep), the thumbnail only (ORB over
  // every pair takes hours), unless asked for.
  config->methods.clear();
  if (a.tau_r_sweep != 1) config->tau_r_sweep.clear();
  config->sweep_both_subplace_modes = false;
  if (!a.have_baselines) config->baselines = {"thumbnail"};
  std::string settings_note;
  for (const std::string& s : a.settings) {
    std::vector<std::string> kv = absl::StrSplit(s, absl::MaxSplits('=', 1));
    double x = 0;
    if (kv.size() != 2 || !absl::SimpleAtod(kv[1], &x)) {
      return absl::InvalidArgumentError(absl::StrCat("--set takes PARAM=V, got '", s, "'"));
    }
    if (absl::Status st = topos::bench::SetSweepParameter(kv[0], x, &*config); !st.ok()) {
      return absl::InvalidArgumentError(absl::StrCat("--set ", s, ": ", st.message()));
    }
    absl::StrAppend(&settings_note, settings_note.empty() ? " --set " : ",", s);
  }
  absl::StatusOr<std::string> text = ReadFile(a.manifest, "--manifest");
  if (!text.ok()) return text.status();
  absl::StatusOr<topos::bench::Suite> suite = topos::bench::ParseSuite(*text);
  if (!suite.ok()) return suite.status();
  absl::StatusOr<std::vector<const topos::bench::SuitePair*>> pairs =
      topos::bench::SelectPairs(*suite, a.suite);
  if (!pairs.ok()) return pairs.status();
  if (!a.pair_names.empty()) {
    std::vector<const topos::bench::SuitePair*> named;
    for (const std::string& n : a.pair_names) {
      bool found = false;
      for (const topos::bench::SuitePair* p : *pairs) {
        if (p->name == n) {
          named.push_back(p);
          found = true;
        }
      }
      if (!found) {
        return absl::InvalidArgumentError(
            absl::StrCat("--pair ", n, " is not a ", a.suite, " pair"));
      }
    }
    *pairs = std::move(named);
  }
  topos::bench::FeatureCache cache(a.cache_dir);
  std::vector<topos::bench::ReportTable> tables;
  std::string markdown;
  if (!a.sweep.empty()) {
    std::vector<std::string> kv = absl::StrSplit(a.sweep, absl::MaxSplits('=', 1));
    std::vector<double> values;
    for (absl::string_view v :
         absl::StrSplit(kv.size() == 2 ? kv[1] : "", ',', absl::SkipEmpty())) {
      double x = 0;
      if (!absl::SimpleAtod(v, &x)) {
        return absl::InvalidArgumentError(
            absl::StrCat("--sweep: '", std::string(v), "' is not a number"));
      }
      values.push_back(x);
    }
    if (kv.size() != 2 || values.empty()) {
      return absl::InvalidArgumentError("--sweep takes PARAM=V[,V...]");
    }
    absl::StatusOr<topos::bench::ReportTable> t = topos::bench::RunSweep(
        *suite, *pairs, *config, a.data_dir, &cache, kv[0], values, Progress);
    if (!t.ok()) return t.status();
    markdown = topos::bench::TableToMarkdown(*t);
    tables.push_back(std::move(*t));
  } else {
    absl::StatusOr<topos::bench::SuiteOutcome> outcome =
        topos::bench::RunSuite(*suite, *pairs, *config, a.data_dir, &cache, Progress);
    if (!outcome.ok()) return outcome.status();
    outcome->configuration = absl::StrCat("Suite '", a.suite, "', --config ", a.config,
                                          a.method.empty() ? "" : " --method " + a.method,
                                          settings_note);
    markdown = topos::bench::SuiteToMarkdown(*outcome);
    tables = topos::bench::SuiteTables(*outcome);
  }
  std::fprintf(stderr, "descriptors: %d traversals described, %d from the cache\n",
               cache.computed(), cache.reused());
  if (!a.out_dir.empty()) {
    std::error_code ec;
    std::filesystem::create_directories(a.out_dir, ec);
    for (const topos::bench::ReportTable& t : tables) {
      std::ofstream(std::filesystem::path(a.out_dir) / (t.name + ".csv"))
          << topos::bench::TableToCsv(t);
    }
    std::ofstream md(std::filesystem::path(a.out_dir) /
                     (a.sweep.empty() ? "suite.md" : "sweep.md"));
    md << markdown;
    if (!md) return absl::InternalError(absl::StrCat("cannot write into --out ", a.out_dir));
  }
  std::fputs(markdown.c_str(), stdout);
  return absl::OkStatus();
}

}  // namespace

int main(int argc, char** argv) {
  topos::TuneAllocatorForFrames();
  Args args;
  if (int code = Parse(argc, argv, &args); code >= 0) return code;
  if (absl::Status s = args.suite.empty() ? Run(args) : RunSuiteMode(args); !s.ok()) {
    std::fprintf(stderr, "topos-eval: %s\n", std::string(s.message()).c_str());
    return 1;
  }
  return 0;
}
