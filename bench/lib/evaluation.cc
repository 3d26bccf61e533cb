#include "bench/lib/evaluation.h"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <filesystem>
#include <set>
#include <sstream>
#include <utility>

#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "absl/strings/str_split.h"
#include "absl/strings/strip.h"
#include "bench/lib/baselines.h"
#include "core/candidate_index.h"
#include "core/chi_square.h"
#include "core/descriptor_normalizer.h"
#include "core/status_macros.h"
#include "opencv2/imgcodecs.hpp"

namespace topos::bench {
namespace {

bool IsImageFile(const std::filesystem::path& p) {
  std::string ext = p.extension().string();
  std::transform(ext.begin(), ext.end(), ext.begin(),
                 [](unsigned char c) { return std::tolower(c); });
  return ext == ".jpg" || ext == ".jpeg" || ext == ".png";
}

// Frame ids: traversal in the high half, frame index + 1 in the low half, so
// ids increase along each stream and say where every learned frame came from.
uint64_t FrameId(int traversal, int frame) {
  return (static_cast<uint64_t>(traversal) << 32) | static_cast<uint64_t>(frame + 1);
}
std::pair<int, int> FromFrameId(uint64_t id) {
  return {static_cast<int>(id >> 32), static_cast<int>((id & 0xffffffffu) - 1)};
}

absl::StatusOr<cv::Mat> FrameOf(const Traversal& t, int index) {
  if (!t.frames.empty()) return t.frames[index];
  cv::Mat image;
  try {
    image = cv::imread(t.frame_paths[index], cv::IMREAD_COLOR);
  } catch (const cv::Exception& e) {
    image.release();
  }
  if (image.empty()) {
    return absl::InvalidArgumentError(
        absl::StrCat("traversal ", t.name, ": cannot decode frame ", index, " (",
                     std::filesystem::path(t.frame_paths[index]).filename().string(), ")"));
  }
  return image;
}

std::string JsonString(const std::string& s) {
  std::string out = "\"";
  for (char c : s) {
    if (c == '"' || c == '\\') {
      out += '\\';
      out += c;
    } else if (static_cast<unsigned char>(c) < 0x20) {
      out += absl::StrFormat("\\u%04x", static_cast<int>(c));
    } else {
      out += c;
    }
  }
  return out + "\"";
}

std::string JsonNumber(double x) {
  if (!std::isfinite(x)) return "null";
  return absl::StrFormat("%.6g", x);
}

// Pearson distance 1 - ρ between two descriptors.
cv::Mat PearsonDistances(const std::vector<FrameFeatures>& queries,
                         const std::vector<FrameFeatures>& references) {
  std::vector<std::vector<double>> zq, zr;
  for (const auto& f : queries) zq.push_back(StandardizeForCorrelation(f.descriptor));
  for (const auto& f : references) zr.push_back(StandardizeForCorrelation(f.descriptor));
  cv::Mat d(static_cast<int>(zq.size()), static_cast<int>(zr.size()), CV_32F);
  for (size_t q = 0; q < zq.size(); ++q) {
    for (size_t r = 0; r < zr.size(); ++r) {
      d.at<float>(static_cast<int>(q), static_cast<int>(r)) =
          static_cast<float>(1.0 - CorrelationOfStandardized(zq[q], zr[r]));
    }
  }
  return d;
}

cv::Mat ChiSquareDistances(const std::vector<FrameFeatures>& queries,
                           const std::vector<FrameFeatures>& references) {
  cv::Mat d(static_cast<int>(queries.size()), static_cast<int>(references.size()), CV_32F);
  for (size_t q = 0; q < queries.size(); ++q) {
    for (size_t r = 0; r < references.size(); ++r) {
      d.at<float>(static_cast<int>(q), static_cast<int>(r)) =
          static_cast<float>(ChiSquareDistance(queries[q].descriptor, references[r].descriptor));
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
  for (const auto& f : references) raw.push_back(f.descriptor);
  TOPOS_ASSIGN_OR_RETURN(DescriptorNormalizer normalizer, DescriptorNormalizer::Fit(raw, options));
  DescriptorNormalizer query_normalizer = normalizer;
  if (per_traversal) {
    // Same kept dimensions, statistics of the query traversal itself.
    std::vector<std::vector<float>> raw_queries;
    for (const auto& f : queries) raw_queries.push_back(f.descriptor);
    TOPOS_ASSIGN_OR_RETURN(query_normalizer, normalizer.Refit(raw_queries));
  }
  std::vector<std::vector<float>> zq, zr;
  for (const auto& f : queries) {
    TOPOS_ASSIGN_OR_RETURN(std::vector<float> z, query_normalizer.Apply(f.descriptor));
    zq.push_back(std::move(z));
  }
  for (const auto& f : references) {
    TOPOS_ASSIGN_OR_RETURN(std::vector<float> z, normalizer.Apply(f.descriptor));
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

// What is computed once per frame.
struct TraversalFeatures {
  std::vector<FrameFeatures> bubble;
  std::vector<cv::Mat> thumbnails;
  std::vector<cv::Mat> orb;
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
    TOPOS_ASSIGN_OR_RETURN(cv::Mat frame, FrameOf(t, i));
    FrameFeatures features;
    if (absl::Status s = extractor.Compute(frame, &features); !s.ok()) {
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

// Keeps one subplace of every frame (the "without subplaces" runs).
void CollapseSubplaces(DetectedPlace* place) {
  Subplace all;
  for (int i = 0; i < static_cast<int>(place->frame_ids.size()); ++i) all.members.push_back(i);
  all.mean = place->mean;
  place->subplaces.assign(1, std::move(all));
}

}  // namespace

absl::StatusOr<Traversal> LoadTraversal(const std::string& dir) {
  std::error_code ec;
  if (!std::filesystem::is_directory(dir, ec)) {
    return absl::InvalidArgumentError(absl::StrCat("traversal is not a folder: ", dir));
  }
  Traversal t;
  std::filesystem::path path(dir);
  t.name = (path.has_filename() ? path : path.parent_path()).filename().string();
  for (const auto& entry : std::filesystem::directory_iterator(dir, ec)) {
    if (entry.is_regular_file() && IsImageFile(entry.path())) {
      t.frame_paths.push_back(entry.path().string());
    }
  }
  if (ec) return absl::InvalidArgumentError(absl::StrCat("cannot list ", dir, ": ", ec.message()));
  std::sort(t.frame_paths.begin(), t.frame_paths.end());
  if (t.frame_paths.empty()) {
    return absl::InvalidArgumentError(absl::StrCat("traversal ", t.name, " holds no jpg/png"));
  }
  return t;
}

void CorrespondenceTable::AddRow(std::vector<int> row) {
  const int r = static_cast<int>(rows_.size());
  for (size_t t = 0; t < row.size(); ++t) {
    if (row[t] >= 0) rows_of_[t][row[t]].push_back(r);
  }
  rows_.push_back(std::move(row));
}

CorrespondenceTable CorrespondenceTable::ByIndex(const std::vector<int>& traversal_sizes) {
  CorrespondenceTable table(static_cast<int>(traversal_sizes.size()));
  const int longest = traversal_sizes.empty()
                          ? 0
                          : *std::max_element(traversal_sizes.begin(), traversal_sizes.end());
  for (int i = 0; i < longest; ++i) {
    std::vector<int> row(traversal_sizes.size(), -1);
    for (size_t t = 0; t < traversal_sizes.size(); ++t) {
      if (i < traversal_sizes[t]) row[t] = i;
    }
    table.AddRow(std::move(row));
  }
  return table;
}

absl::StatusOr<CorrespondenceTable> CorrespondenceTable::FromCsv(
    const std::string& csv_text, const std::vector<Traversal>& traversals) {
  std::vector<std::string> lines = absl::StrSplit(csv_text, '\n', absl::SkipWhitespace());
  if (lines.empty()) return absl::InvalidArgumentError("ground truth CSV is empty");
  auto fields_of = [](const std::string& line) {
    std::vector<std::string> fields = absl::StrSplit(absl::StripSuffix(line, "\r"), ',');
    for (auto& f : fields) f = std::string(absl::StripAsciiWhitespace(f));
    return fields;
  };
  const std::vector<std::string> header = fields_of(lines[0]);
  // column -> traversal, and per traversal: frame file name -> index.
  std::vector<int> traversal_of_column(header.size(), -1);
  int mapped = 0;
  for (size_t c = 0; c < header.size(); ++c) {
    for (size_t t = 0; t < traversals.size(); ++t) {
      if (header[c] == traversals[t].name) {
        traversal_of_column[c] = static_cast<int>(t);
        ++mapped;
        break;
      }
    }
  }
  if (mapped < 2) {
    return absl::InvalidArgumentError(
        "ground truth CSV: the header must name at least two traversal folders");
  }
  std::vector<std::map<std::string, int>> index_of_name(traversals.size());
  for (size_t t = 0; t < traversals.size(); ++t) {
    for (size_t i = 0; i < traversals[t].frame_paths.size(); ++i) {
      index_of_name[t][std::filesystem::path(traversals[t].frame_paths[i]).filename().string()] =
          static_cast<int>(i);
    }
  }
  CorrespondenceTable table(static_cast<int>(traversals.size()));
  for (size_t l = 1; l < lines.size(); ++l) {
    const std::vector<std::string> fields = fields_of(lines[l]);
    if (fields.size() != header.size()) {
      return absl::InvalidArgumentError(absl::StrCat("ground truth CSV line ", l + 1, ": ",
                                                     fields.size(), " fields, header has ",
                                                     header.size()));
    }
    std::vector<int> row(traversals.size(), -1);
    for (size_t c = 0; c < fields.size(); ++c) {
      const int t = traversal_of_column[c];
      if (t < 0 || fields[c].empty()) continue;
      const std::string name = std::filesystem::path(fields[c]).filename().string();
      int index = -1;
      if (auto it = index_of_name[t].find(name); it != index_of_name[t].end()) {
        index = it->second;
      } else if (!absl::SimpleAtoi(fields[c], &index) || index < 0 ||
                 index >= traversals[t].size()) {
        return absl::InvalidArgumentError(absl::StrCat("ground truth CSV line ", l + 1,
                                                       ": no frame '", name, "' in traversal ",
                                                       traversals[t].name));
      }
      row[t] = index;
    }
    table.AddRow(std::move(row));
  }
  return table;
}

std::vector<int> CorrespondenceTable::Counterparts(int from, int frame, int to,
                                                   int tolerance) const {
  std::set<int> out;
  if (from == to) return {};
  auto it = rows_of_[from].find(frame);
  if (it == rows_of_[from].end()) return {};
  for (int r : it->second) {
    const int g = rows_[r][to];
    if (g < 0) continue;
    for (int k = g - tolerance; k <= g + tolerance; ++k) {
      if (k >= 0) out.insert(k);
    }
  }
  return {out.begin(), out.end()};
}

std::vector<std::pair<int, int>> CorrespondenceTable::Pairs(int query_traversal,
                                                            int reference_traversal) const {
  std::vector<std::pair<int, int>> out;
  for (const auto& row : rows_) {
    if (row[query_traversal] >= 0 && row[reference_traversal] >= 0) {
      out.emplace_back(row[query_traversal], row[reference_traversal]);
    }
  }
  return out;
}

EvaluationConfig DefaultConfig() { return EvaluationConfig(); }

EvaluationConfig ThesisConfig() {
  EvaluationConfig c;
  c.descriptor.illumination.method = IlluminationMethod::kAdaptiveGamma;
  c.descriptor.focal_length_px = 466.0;
  c.descriptor.reference_width = 640;
  c.detector.min_window_length = 3;
  c.detector.window_close_length = 3;
  c.detector.min_place_frames = 15;
  c.detector.intensity_coherency_threshold = 0.8;
  c.detector.hue_coherency_threshold = 0.5;
  c.detector.min_value_mean = 0.2;
  c.detector.min_value_variance = 0.001;
  c.memory.recognition_threshold = 1.8;
  return c;
}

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
  std::vector<const Traversal*> all;
  for (const Traversal& t : learn) all.push_back(&t);
  for (const Traversal& t : revisit) all.push_back(&t);
  for (const Traversal* t : all) {
    if (t->size() == 0) {
      return absl::InvalidArgumentError(absl::StrCat("traversal ", t->name, " has no frame"));
    }
  }
  const int first_revisit = static_cast<int>(learn.size());

  TOPOS_ASSIGN_OR_RETURN(std::unique_ptr<BubbleDescriptor> extractor,
                         BubbleDescriptor::Create(config.descriptor));
  TOPOS_ASSIGN_OR_RETURN(PlaceMemory memory, PlaceMemory::Create(config.memory));
  TOPOS_RETURN_IF_ERROR(config.detector.Validate());

  std::vector<TraversalFeatures> features;
  for (size_t t = 0; t < all.size(); ++t) {
    const bool baselines = t == 0 || static_cast<int>(t) >= first_revisit;
    TOPOS_ASSIGN_OR_RETURN(TraversalFeatures f,
                           ComputeFeatures(*all[t], *extractor, config, baselines));
    features.push_back(std::move(f));
  }

  EvaluationReport report;
  report.tolerance = config.tolerance;
  report.places_evaluated = config.places;
  for (const Traversal& t : learn) report.learn_names.push_back(t.name);
  for (const Traversal& t : revisit) report.revisit_names.push_back(t.name);

  // True iff at least half of `frames` (of traversal t) have a counterpart
  // among `held` (frame ids of learned frames).
  auto half_have_counterparts = [&](int t, const std::vector<int>& frames,
                                    const std::set<uint64_t>& held) {
    int with = 0;
    for (int f : frames) {
      bool found = false;
      for (int u = 0; u < static_cast<int>(all.size()) && !found; ++u) {
        for (int g : ground_truth.Counterparts(t, f, u, config.tolerance)) {
          if (held.count(FrameId(u, g))) {
            found = true;
            break;
          }
        }
      }
      with += found ? 1 : 0;
    }
    return 2 * with >= static_cast<int>(frames.size()) && !frames.empty();
  };

  for (int t = 0; config.places && t < static_cast<int>(all.size()); ++t) {
    TOPOS_ASSIGN_OR_RETURN(PlaceDetector detector, PlaceDetector::Create(config.detector));
    std::vector<DetectedPlace> places;
    for (int f = 0; f < all[t]->size(); ++f) {
      TOPOS_ASSIGN_OR_RETURN(FrameResult r, detector.Push(FrameId(t, f), features[t].bubble[f]));
      if (r.closed_place) places.push_back(std::move(*r.closed_place));
    }
    FinishResult finish = detector.Finish();
    if (finish.closed_place) places.push_back(std::move(*finish.closed_place));

    for (DetectedPlace& place : places) {
      if (!config.subplaces) CollapseSubplaces(&place);
      PlaceDecisionRecord record;
      record.traversal = t;
      for (uint64_t id : place.frame_ids) record.frames.push_back(FromFrameId(id).second);
      if (t < first_revisit) {
        TOPOS_ASSIGN_OR_RETURN(Decision d, memory.Learn(place, all[t]->name));
        record.place_id = d.place_id;
        report.decisions.push_back(std::move(record));
        continue;
      }
      // The memory as it was before this place: all held frames, and per place.
      std::set<uint64_t> prior;
      std::map<uint64_t, std::set<uint64_t>> prior_of_place;
      for (const LearnedPlace& p : memory.places()) {
        prior.insert(p.frame_ids.begin(), p.frame_ids.end());
        prior_of_place[p.id].insert(p.frame_ids.begin(), p.frame_ids.end());
      }
      TOPOS_ASSIGN_OR_RETURN(Decision d, memory.Observe(place, all[t]->name));
      record.recognized = d.kind == DecisionKind::kRecognized;
      record.place_id = d.place_id;
      record.score = d.score;
      record.has_counterpart = half_have_counterparts(t, record.frames, prior);
      if (record.recognized) {
        record.correct = half_have_counterparts(t, record.frames, prior_of_place[d.place_id]);
      }
      PlaceMetrics& m = report.places;
      ++m.revisit_places;
      m.with_counterpart += record.has_counterpart ? 1 : 0;
      if (record.recognized) {
        ++m.recognitions;
        (record.correct ? m.true_recognitions : m.false_recognitions)++;
      }
      report.decisions.push_back(std::move(record));
    }
  }
  PlaceMetrics& m = report.places;
  m.learned_places = memory.size();
  m.precision = m.recognitions > 0 ? static_cast<double>(m.true_recognitions) / m.recognitions : 0;
  m.recall =
      m.with_counterpart > 0 ? static_cast<double>(m.true_recognitions) / m.with_counterpart : 0;

  // Frame-level retrieval: each revisit against the first learn traversal.
  const TraversalFeatures& ref = features[0];
  for (int v = first_revisit; v < static_cast<int>(all.size()); ++v) {
    const TraversalFeatures& qry = features[v];
    const std::vector<std::pair<int, int>> pairs = ground_truth.Pairs(v, 0);
    TOPOS_ASSIGN_OR_RETURN(RetrievalGroundTruth truth,
                           RetrievalGroundTruth::FromCorrespondences(all[v]->size(), all[0]->size(),
                                                                     pairs, config.tolerance));
    if (truth.QueriesWithMatch() == 0) continue;  // nothing to score
    std::vector<std::pair<std::string, cv::Mat>> matrices;
    matrices.emplace_back("bubble_chi2", ChiSquareDistances(qry.bubble, ref.bubble));
    matrices.emplace_back("bubble_pearson", PearsonDistances(qry.bubble, ref.bubble));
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
        TOPOS_ASSIGN_OR_RETURN(
            cv::Mat d, StandardizedDistances(qry.bubble, ref.bubble, options, variant.metric,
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
    for (auto& [name, d] : matrices) {
      TOPOS_ASSIGN_OR_RETURN(RetrievalMetrics metrics, EvaluateRetrieval(d, truth));
      report.retrieval.push_back({name, all[v]->name, all[0]->name, std::move(metrics)});
    }
  }
  return report;
}

std::string ReportToJson(const EvaluationReport& report) {
  const PlaceMetrics& m = report.places;
  const double r1 = report.retrieval.empty() ? NAN : report.retrieval.front().metrics.recall_at_1;
  std::ostringstream o;
  o << "{\n";
  o << "  \"precision\": " << (report.places_evaluated ? JsonNumber(m.precision) : "null") << ",\n";
  o << "  \"recall\": " << (report.places_evaluated ? JsonNumber(m.recall) : "null") << ",\n";
  o << "  \"recall_at_1\": " << JsonNumber(r1) << ",\n";
  o << "  \"tolerance\": " << report.tolerance << ",\n";
  auto names = [](const std::vector<std::string>& v) {
    std::string s = "[";
    for (size_t i = 0; i < v.size(); ++i) s += (i ? ", " : "") + JsonString(v[i]);
    return s + "]";
  };
  o << "  \"learn\": " << names(report.learn_names) << ",\n";
  o << "  \"revisit\": " << names(report.revisit_names) << ",\n";
  o << "  \"places\": {\"revisit_places\": " << m.revisit_places
    << ", \"with_counterpart\": " << m.with_counterpart << ", \"recognitions\": " << m.recognitions
    << ", \"true_recognitions\": " << m.true_recognitions
    << ", \"false_recognitions\": " << m.false_recognitions
    << ", \"learned_places\": " << m.learned_places << "},\n";
  o << "  \"retrieval\": [";
  for (size_t i = 0; i < report.retrieval.size(); ++i) {
    const RetrievalRow& r = report.retrieval[i];
    o << (i ? ",\n    " : "\n    ") << "{\"method\": " << JsonString(r.method)
      << ", \"query\": " << JsonString(r.query) << ", \"reference\": " << JsonString(r.reference)
      << ", \"recall_at_1\": " << JsonNumber(r.metrics.recall_at_1)
      << ", \"recall_at_5\": " << JsonNumber(r.metrics.recall_at_5)
      << ", \"auc_pr\": " << JsonNumber(r.metrics.auc_pr)
      << ", \"queries_with_match\": " << r.metrics.queries_with_match << "}";
  }
  o << "\n  ],\n  \"decisions\": [";
  for (size_t i = 0; i < report.decisions.size(); ++i) {
    const PlaceDecisionRecord& d = report.decisions[i];
    o << (i ? ",\n    " : "\n    ") << "{\"traversal\": " << d.traversal
      << ", \"first_frame\": " << (d.frames.empty() ? -1 : d.frames.front())
      << ", \"last_frame\": " << (d.frames.empty() ? -1 : d.frames.back())
      << ", \"frames\": " << d.frames.size()
      << ", \"recognized\": " << (d.recognized ? "true" : "false")
      << ", \"place_id\": " << d.place_id << ", \"score\": " << JsonNumber(d.score)
      << ", \"has_counterpart\": " << (d.has_counterpart ? "true" : "false")
      << ", \"correct\": " << (d.correct ? "true" : "false") << "}";
  }
  o << "\n  ]\n}\n";
  return o.str();
}

std::string ReportToMarkdown(const EvaluationReport& report) {
  const PlaceMetrics& m = report.places;
  std::string out;
  if (report.places_evaluated) {
    out = absl::StrFormat(
        "| revisit places | with counterpart | recognitions | true | false | precision | recall | "
        "map places |\n|---|---|---|---|---|---|---|---|\n| %d | %d | %d | %d | %d | %.3f | %.3f | "
        "%d |\n\n",
        m.revisit_places, m.with_counterpart, m.recognitions, m.true_recognitions,
        m.false_recognitions, m.precision, m.recall, m.learned_places);
  }
  absl::StrAppend(&out, "| method | query | reference | R@1 | R@5 | AUC-PR |\n",
                  "|---|---|---|---|---|---|\n");
  for (const RetrievalRow& r : report.retrieval) {
    absl::StrAppend(&out, absl::StrFormat("| %s | %s | %s | %.3f | %.3f | %.3f |\n", r.method,
                                          r.query, r.reference, r.metrics.recall_at_1,
                                          r.metrics.recall_at_5, r.metrics.auc_pr));
  }
  absl::StrAppend(&out, absl::StrFormat("\nTolerance: +-%d frames.\n", report.tolerance));
  return out;
}

}  // namespace topos::bench
