#include "bench/lib/evaluation.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <memory>
#include <span>
#include <tuple>
#include <utility>

#include "absl/strings/str_cat.h"
#include "bench/lib/baselines.h"
#include "core/candidate_index.h"
#include "core/chi_square.h"
#include "core/descriptor_normalizer.h"
#include "core/pipeline_options.h"
#include "core/status_macros.h"

namespace topos::bench {
namespace {

// Pearson distance 1 - ρ over the values [begin, begin + length) of each
// descriptor (the place memory's ρ when that range is the place view).
cv::Mat PearsonDistances(const std::vector<FrameFeatures>& queries,
                         const std::vector<FrameFeatures>& references, int begin, int length) {
  auto view = [&](const FrameFeatures& f) {
    return std::span<const float>(f.descriptor).subspan(begin, length);
  };
  std::vector<std::vector<double>> zq, zr;
  for (const auto& f : queries) zq.push_back(StandardizeForCorrelation(view(f)));
  for (const auto& f : references) zr.push_back(StandardizeForCorrelation(view(f)));
  cv::Mat d(static_cast<int>(zq.size()), static_cast<int>(zr.size()), CV_32F);
  for (size_t q = 0; q < zq.size(); ++q) {
    for (size_t r = 0; r < zr.size(); ++r) {
      d.at<float>(static_cast<int>(q), static_cast<int>(r)) =
          static_cast<float>(1.0 - CorrelationOfStandardized(zq[q], zr[r]));
    }
  }
  return d;
}

// The 600 bubble values (without a gradient block after them).
std::span<const float> BubbleValues(const FrameFeatures& f) {
  return std::span<const float>(f.descriptor).first(kBubbleDescriptorLength);
}

cv::Mat ChiSquareDistances(const std::vector<FrameFeatures>& queries,
                           const std::vector<FrameFeatures>& references) {
  cv::Mat d(static_cast<int>(queries.size()), static_cast<int>(references.size()), CV_32F);
  for (size_t q = 0; q < queries.size(); ++q) {
    for (size_t r = 0; r < references.size(); ++r) {
      d.at<float>(static_cast<int>(q), static_cast<int>(r)) =
          static_cast<float>(ChiSquareDistance(BubbleValues(queries[q]), BubbleValues(references[r])));
    }
  }
  return d;
}

enum class VectorDistance { kEuclidean, kCosine };

// Distances between descriptors standardised by a normaliser fitted on the
// references.
absl::StatusOr<cv::Mat> StandardizedDistances(const std::vector<FrameFeatures>& queries,
                                              const std::vector<FrameFeatures>& references,
                                              const DescriptorNormalizerOptions& options,
                                              VectorDistance metric, bool per_traversal) {
  std::vector<std::vector<float>> raw;
  raw.reserve(references.size());
  auto bubbles = [](const FrameFeatures& f) {
    const std::span<const float> b = BubbleValues(f);
    return std::vector<float>(b.begin(), b.end());
  };
  for (const auto& f : references) raw.push_back(bubbles(f));
  TOPOS_ASSIGN_OR_RETURN(DescriptorNormalizer normalizer, DescriptorNormalizer::Fit(raw, options));
  DescriptorNormalizer query_normalizer = normalizer;
  if (per_traversal) {
    // Same kept dimensions, statistics of the query traversal itself.
    std::vector<std::vector<float>> raw_queries;
    for (const auto& f : queries) raw_queries.push_back(bubbles(f));
    TOPOS_ASSIGN_OR_RETURN(query_normalizer, normalizer.Refit(raw_queries));
  }
  std::vector<std::vector<float>> zq, zr;
  for (const auto& f : queries) {
    TOPOS_ASSIGN_OR_RETURN(std::vector<float> z, query_normalizer.Apply(bubbles(f)));
    zq.push_back(std::move(z));
  }
  for (const auto& f : references) {
    TOPOS_ASSIGN_OR_RETURN(std::vector<float> z, normalizer.Apply(bubbles(f)));
    zr.push_back(std::move(z));
  }
  cv::Mat d(static_cast<int>(zq.size()), static_cast<int>(zr.size()), CV_32F);
  for (size_t q = 0; q < zq.size(); ++q) {
    for (size_t r = 0; r < zr.size(); ++r) {
      d.at<float>(static_cast<int>(q), static_cast<int>(r)) =
          static_cast<float>(metric == VectorDistance::kCosine ? CosineDistance(zq[q], zr[r])
                                                               : EuclideanDistance(zq[q], zr[r]));
    }
  }
  return d;
}

// a / median(a) + b / median(b): puts two distance matrices of different
// scales on an equal footing before summing them.
cv::Mat SumOfMedianScaled(const cv::Mat& a, const cv::Mat& b) {
  auto scaled = [](const cv::Mat& m) {
    cv::Mat f;
    m.convertTo(f, CV_32F);
    std::vector<float> values(f.begin<float>(), f.end<float>());
    std::nth_element(values.begin(), values.begin() + values.size() / 2, values.end());
    const float median = values[values.size() / 2];
    return median > 0 ? cv::Mat(f / median) : f;
  };
  return scaled(a) + scaled(b);
}

double SecondsSince(std::chrono::steady_clock::time_point start) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
}

// Mean and median of `seconds`, in milliseconds (0, 0 when empty).
std::pair<double, double> MeanAndMedianMs(std::vector<double> seconds) {
  if (seconds.empty()) return {0.0, 0.0};
  double sum = 0;
  for (double s : seconds) sum += s;
  std::sort(seconds.begin(), seconds.end());
  const size_t n = seconds.size();
  const double median = n % 2 ? seconds[n / 2] : 0.5 * (seconds[n / 2 - 1] + seconds[n / 2]);
  return {1e3 * sum / n, 1e3 * median};
}

double SumOf(const std::vector<double>& v) {
  double s = 0;
  for (double x : v) s += x;
  return s;
}

// What is computed once per frame.
struct TraversalFeatures {
  std::vector<FrameFeatures> bubble;
  std::vector<cv::Mat> thumbnails;
  std::vector<cv::Mat> orb;
  std::vector<double> descriptor_seconds;  // BubbleDescriptor::Compute, per frame
};

bool Wants(const EvaluationConfig& config, const std::string& baseline) {
  return std::find(config.baselines.begin(), config.baselines.end(), baseline) !=
         config.baselines.end();
}

absl::StatusOr<TraversalFeatures> ComputeFeatures(const Traversal& t,
                                                  const BubbleDescriptor& extractor,
                                                  const EvaluationConfig& config, bool baselines) {
  TraversalFeatures out;
  for (int i = 0; i < t.size(); ++i) {
    TOPOS_ASSIGN_OR_RETURN(cv::Mat frame, DecodeFrame(t, i));
    FrameFeatures features;
    const auto start = std::chrono::steady_clock::now();
    absl::Status s = extractor.Compute(frame, &features);
    out.descriptor_seconds.push_back(SecondsSince(start));
    if (!s.ok()) {
      return absl::InvalidArgumentError(
          absl::StrCat("traversal ", t.name, " frame ", i, ": ", s.message()));
    }
    out.bubble.push_back(std::move(features));
    if (baselines && Wants(config, "thumbnail")) {
      TOPOS_ASSIGN_OR_RETURN(cv::Mat thumb, PatchNormalizedThumbnail(frame));
      out.thumbnails.push_back(std::move(thumb));
    }
    if (baselines && Wants(config, "orb")) {
      TOPOS_ASSIGN_OR_RETURN(cv::Mat orb, OrbDescriptors(frame));
      out.orb.push_back(std::move(orb));
    }
  }
  return out;
}

// Distance matrices of one query traversal against the reference: the
// bubble rows, and with `full` the opt-in z-score rows and the baselines.
absl::StatusOr<std::vector<std::pair<std::string, cv::Mat>>> RetrievalMatrices(
    const TraversalFeatures& qry, const TraversalFeatures& ref, const EvaluationConfig& config,
    bool full) {
  std::vector<std::pair<std::string, cv::Mat>> matrices;
  // First: the place view under the memory's ρ, i.e. what recognition
  // compares. With the thesis preset that is the whole bubble descriptor, and the
  // thesis's χ² comes first instead.
  if (config.descriptor.gradient_block) {
    matrices.emplace_back("gradient_pearson",
                          PearsonDistances(qry.bubble, ref.bubble, config.detector.place_view_begin,
                                           config.detector.place_view_size()));
  }
  matrices.emplace_back("bubble_chi2", ChiSquareDistances(qry.bubble, ref.bubble));
  matrices.emplace_back("bubble_pearson",
                        PearsonDistances(qry.bubble, ref.bubble, 0, kBubbleDescriptorLength));
  if (!full) return matrices;
  cv::Mat z_nohue, zt_nohue;  // for the thumbnail combinations
  if (config.zscore_rows) {
    struct Variant {
      const char* name;
      bool use_hue;
      int min_order;
      VectorDistance metric;
      bool per_traversal;
      cv::Mat* keep;
      bool blocks = false;
    };
    const Variant variants[] = {
        {"bubble_z_l2", true, 0, VectorDistance::kEuclidean, false, nullptr},
        {"bubble_z_cos", true, 0, VectorDistance::kCosine, false, nullptr},
        {"bubble_z_cos_nohue", false, 0, VectorDistance::kCosine, false, &z_nohue},
        {"bubble_z_cos_nohue_nodc", false, 1, VectorDistance::kCosine, false, nullptr},
        {"bubble_zt_cos", true, 0, VectorDistance::kCosine, true, nullptr},
        {"bubble_zt_cos_nohue", false, 0, VectorDistance::kCosine, true, &zt_nohue},
        {"bubble_zt_cos_nohue_nodc", false, 1, VectorDistance::kCosine, true, nullptr},
        {"bubble_zb_cos_nohue", false, 0, VectorDistance::kCosine, false, nullptr, true},
    };
    for (const Variant& variant : variants) {
      DescriptorNormalizerOptions options;
      options.use_hue = variant.use_hue;
      options.min_harmonic_order = variant.min_order;
      options.standardize_blocks_per_frame = variant.blocks;
      TOPOS_ASSIGN_OR_RETURN(cv::Mat d,
                             StandardizedDistances(qry.bubble, ref.bubble, options, variant.metric,
                                                   variant.per_traversal));
      if (variant.keep != nullptr) *variant.keep = d;
      matrices.emplace_back(variant.name, std::move(d));
    }
  }
  if (Wants(config, "thumbnail")) {
    TOPOS_ASSIGN_OR_RETURN(cv::Mat d, ThumbnailDistanceMatrix(qry.thumbnails, ref.thumbnails));
    if (config.zscore_rows) {
      matrices.emplace_back("bubble_z_nohue+thumbnail", SumOfMedianScaled(z_nohue, d));
      matrices.emplace_back("bubble_zt_nohue+thumbnail", SumOfMedianScaled(zt_nohue, d));
    }
    matrices.emplace_back("thumbnail", std::move(d));
  }
  if (Wants(config, "orb")) {
    TOPOS_ASSIGN_OR_RETURN(cv::Mat s, OrbSimilarityMatrix(qry.orb, ref.orb));
    matrices.emplace_back("orb", SimilarityToDistance(s));
  }
  return matrices;
}

}  // namespace

EvaluationConfig FromPipeline(const PipelineOptions& pipeline) {
  EvaluationConfig c;
  c.descriptor = pipeline.descriptor;
  c.detector = pipeline.detector;
  c.memory = pipeline.memory;
  return c;
}

EvaluationConfig DefaultConfig() { return FromPipeline(DefaultPipelineOptions()); }

EvaluationConfig ThesisConfig() { return FromPipeline(ThesisPipelineOptions()); }

absl::StatusOr<EvaluationReport> RunEvaluation(const std::vector<Traversal>& learn,
                                               const std::vector<Traversal>& revisit,
                                               const CorrespondenceTable& ground_truth,
                                               const EvaluationConfig& config) {
  if (learn.empty()) return absl::InvalidArgumentError("at least one learn traversal is needed");
  if (revisit.empty()) {
    return absl::InvalidArgumentError("at least one revisit traversal is needed");
  }
  if (config.tolerance < 0) {
    return absl::InvalidArgumentError(
        absl::StrCat("tolerance must be >= 0, got ", config.tolerance));
  }
  for (const std::string& b : config.baselines) {
    if (b != "thumbnail" && b != "orb") {
      return absl::InvalidArgumentError(
          absl::StrCat("unknown baseline '", b, "' (expected thumbnail or orb)"));
    }
  }
  for (double tau : config.tau_r_sweep) {
    if (!std::isfinite(tau))
      return absl::InvalidArgumentError("tau_r_sweep: a value is not finite");
  }
  std::vector<const Traversal*> all;
  for (const Traversal& t : learn) all.push_back(&t);
  for (const Traversal& t : revisit) all.push_back(&t);
  std::vector<std::string> names;
  for (const Traversal* t : all) {
    if (t->size() == 0) {
      return absl::InvalidArgumentError(absl::StrCat("traversal ", t->name, " has no frame"));
    }
    if (!t->place_labels.empty() && static_cast<int>(t->place_labels.size()) != t->size()) {
      return absl::InvalidArgumentError(absl::StrCat("traversal ", t->name, ": ",
                                                     t->place_labels.size(), " place labels for ",
                                                     t->size(), " frames"));
    }
    names.push_back(t->name);
  }
  if (ground_truth.traversal_count() != static_cast<int>(all.size())) {
    return absl::InvalidArgumentError(absl::StrCat("ground truth maps ",
                                                   ground_truth.traversal_count(), " traversals, ",
                                                   all.size(), " given"));
  }
  const int first_revisit = static_cast<int>(learn.size());
  TOPOS_RETURN_IF_ERROR(config.detector.Validate());
  TOPOS_RETURN_IF_ERROR(config.memory.Validate());

  // The configured method first, then the others, each once.
  const IlluminationMethod main_method = config.descriptor.illumination.method;
  std::vector<IlluminationMethod> methods = {main_method};
  for (IlluminationMethod m : config.methods) {
    if (std::find(methods.begin(), methods.end(), m) == methods.end()) methods.push_back(m);
  }
  // The sweep, plus the configured τ_r (the map default's 0.85 lies below
  // the thesis's grid), ascending.
  std::vector<double> taus = config.tau_r_sweep;
  if (std::find(taus.begin(), taus.end(), config.memory.recognition_threshold) == taus.end()) {
    taus.push_back(config.memory.recognition_threshold);
  }
  std::sort(taus.begin(), taus.end());
  std::vector<bool> subplace_modes = {config.subplaces};
  if (config.sweep_both_subplace_modes) subplace_modes = {true, false};

  EvaluationReport report;
  report.illumination = std::string(IlluminationMethodName(main_method));
  report.tau_r = config.memory.recognition_threshold;
  report.subplaces = config.subplaces;
  report.tolerance = config.tolerance;
  report.places_evaluated = config.places;
  for (const Traversal& t : learn) report.learn_names.push_back(t.name);
  for (const Traversal& t : revisit) report.revisit_names.push_back(t.name);

  for (IlluminationMethod method : methods) {
    const bool is_main = method == main_method;
    const std::string method_name(IlluminationMethodName(method));
    BubbleDescriptorOptions descriptor = config.descriptor;
    descriptor.illumination.method = method;
    TOPOS_ASSIGN_OR_RETURN(std::unique_ptr<BubbleDescriptor> extractor,
                           BubbleDescriptor::Create(descriptor));
    std::vector<TraversalFeatures> features;
    TimingRow timing;
    timing.illumination = method_name;
    std::vector<double> descriptor_seconds, push_seconds;
    for (size_t t = 0; t < all.size(); ++t) {
      // The baselines do not depend on the method: computed once, for the
      // reference and the queries.
      const bool baselines = is_main && (t == 0 || static_cast<int>(t) >= first_revisit);
      TOPOS_ASSIGN_OR_RETURN(TraversalFeatures f,
                             ComputeFeatures(*all[t], *extractor, config, baselines));
      descriptor_seconds.insert(descriptor_seconds.end(), f.descriptor_seconds.begin(),
                                f.descriptor_seconds.end());
      timing.frames += all[t]->size();
      features.push_back(std::move(f));
    }
    std::tie(timing.descriptor_ms_mean, timing.descriptor_ms_p50) =
        MeanAndMedianMs(descriptor_seconds);

    if (config.places) {
      std::vector<DetectedTraversal> detected;
      for (int t = 0; t < static_cast<int>(all.size()); ++t) {
        absl::StatusOr<DetectedTraversal> d = DetectPlaces(t, features[t].bubble, config.detector);
        if (!d.ok()) {
          return absl::InvalidArgumentError(
              absl::StrCat("traversal ", all[t]->name, ": ", d.status().message()));
        }
        push_seconds.insert(push_seconds.end(), d->push_seconds.begin(), d->push_seconds.end());
        if (!all[t]->place_labels.empty()) {
          std::vector<std::vector<int>> frames;
          for (const DetectedPlace& p : d->places) {
            frames.emplace_back();
            for (uint64_t id : p.frame_ids) frames.back().push_back(FromFrameId(id).second);
          }
          report.detection.push_back(
              {method_name, all[t]->name, EvaluatePlaceDetection(frames, all[t]->place_labels)});
        }
        detected.push_back(std::move(*d));
      }
      // The configured τ_r and subplace mode: the method's headline run.
      TOPOS_ASSIGN_OR_RETURN(ReplayResult main_run,
                             ReplayMemory(detected, names, first_revisit, config.memory,
                                          config.subplaces, ground_truth, config.tolerance));
      auto run_of = [&](const ReplayResult& r, bool subplaces, double tau) {
        return PlaceRun{method_name, subplaces, tau, r.overall, r.per_revisit, r.counts};
      };
      report.by_method.push_back(
          run_of(main_run, config.subplaces, config.memory.recognition_threshold));
      for (bool subplaces : subplace_modes) {
        for (double tau : taus) {
          if (subplaces == config.subplaces && tau == config.memory.recognition_threshold) {
            report.sweep.push_back(run_of(main_run, subplaces, tau));
            continue;
          }
          PlaceMemoryOptions memory = config.memory;
          memory.recognition_threshold = tau;
          TOPOS_ASSIGN_OR_RETURN(ReplayResult r,
                                 ReplayMemory(detected, names, first_revisit, memory, subplaces,
                                              ground_truth, config.tolerance));
          report.sweep.push_back(run_of(r, subplaces, tau));
        }
      }
      std::tie(timing.detector_ms_mean, timing.detector_ms_p50) = MeanAndMedianMs(push_seconds);
      std::tie(timing.memory_ms_mean, timing.memory_ms_p50) =
          MeanAndMedianMs(main_run.decision_seconds);
      timing.places = static_cast<int>(main_run.decision_seconds.size());
      timing.decision_ms_per_frame =
          1e3 * (SumOf(push_seconds) + SumOf(main_run.decision_seconds)) / timing.frames;
      if (is_main) {
        report.places = main_run.overall;
        report.places_per_revisit = main_run.per_revisit;
        report.counts = main_run.counts;
        report.decisions = std::move(main_run.decisions);
      }
    }
    report.timing.push_back(timing);

    // Frame-level retrieval: each revisit against the first learn traversal.
    const TraversalFeatures& ref = features[0];
    for (int v = first_revisit; v < static_cast<int>(all.size()); ++v) {
      const std::vector<std::pair<int, int>> pairs = ground_truth.Pairs(v, 0);
      TOPOS_ASSIGN_OR_RETURN(RetrievalGroundTruth truth,
                             RetrievalGroundTruth::FromCorrespondences(
                                 all[v]->size(), all[0]->size(), pairs, config.tolerance));
      if (truth.QueriesWithMatch() == 0) continue;  // nothing to score
      TOPOS_ASSIGN_OR_RETURN(auto matrices, RetrievalMatrices(features[v], ref, config, is_main));
      for (auto& [name, d] : matrices) {
        TOPOS_ASSIGN_OR_RETURN(RetrievalMetrics metrics, EvaluateRetrieval(d, truth));
        // Rows of the pipeline's own descriptor depend on the method; the
        // baselines do not.
        const bool ours = name.rfind("bubble_", 0) == 0 || name.rfind("gradient_", 0) == 0;
        report.retrieval.push_back({name, all[v]->name, all[0]->name, std::move(metrics),
                                    ours ? method_name : std::string()});
      }
    }
  }
  return report;
}

}  // namespace topos::bench
