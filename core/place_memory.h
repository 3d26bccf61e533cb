// PlaceMemory: the hierarchical place memory — recognition and learning of
// detected places (thesis §1.2, §3.3, §3.5, §3.6).
//
// Learned places are the leaves of a single-linkage tree (core/place_tree.h)
// over their anchor means. Every node — internal node, leaf (place) and learned
// subplace — keeps a one-class RBF SVM (core/one_class_svm.h) trained when the
// node changes, never at query time. Internal nodes also keep their mean,
// weighted by member frame count and refreshed whenever a place grows.
//
// Two recognition rules (PlaceMemoryOptions::rule):
//
// kTreeWalk, the thesis (§3.5). Recognition of a detected place D with subplaces D_j (weights
// w_j = |D_j| / Σ|D_j|) walks down from the root: at each level it picks the
// child N' maximising g_N'(D) = Σ_j w_j (ρ(Ī_j, Ī_N') + η_N'(D_j)) (ρ the
// Pearson correlation over the 600 values, η the fraction of D_j's frames the
// node's SVM accepts, ties to the first child) and stops with "new place" when
// g <= τ_r. At a leaf, the learned subplace l maximising
// f_l(D) = Σ_j w_j (ρ(Ī_j, Ī_l) + η_l(D_j)) is reported with f as the score.
//
// kBestPlace, the map defaults' precision-first rule (a Topos extension):
// every learned place — for memories beyond exact_walk_max_places, the
// candidate index's candidate_count candidates — is scored with the walk's
// own g_leaf(D), and D is recognised as the best place b only when
//   1. g_b > τ_r, and
//   2. g_b − g_c >= recognition_margin, c the runner-up, except that
//      sequence_margin replaces recognition_margin when b is within
//      sequence_hops topological links (below) of the place the robot was in
//      just before D
//      (ObserveContext::previous_place_id): a recognition that continues the
//      robot's path through the map needs less evidence than a jump;
//   3. b is not the previous place itself: the detector has just cut the
//      stream between the two, so recognising D as that place would merge
//      two places the detector separated.
//   The path rule (path_threshold < τ_r; off by default and in maps stored
//   before it): rule 1 asks only g_b > path_threshold, and rule 2 uses
//   sequence_margin, when b continues a path of path_length places: b is
//   one to sequence_hops links from the place the previous detected place
//   of the stream most likely was (ObserveContext::path_place_id: the place
//   it was recognised as, or, if it was learned, its best place when that
//   scored above path_threshold), neither that place itself nor the one
//   the path came from before it (no step back), and the path so far holds
//   at least path_length such places (ObserveContext::path_length; a place
//   recognised above τ_r counts as a path of path_length). With
//   path_vote_fraction > 0 the relaxed threshold also needs that fraction
//   of D's frames to match best (ρ per frame) a frame of b rather than of
//   b's neighbours: a path says the robot is near b, the frames say it is
//   at b and not one place on (the false recognitions along a path are the
//   place next to the right one). Frames compared: the leaves' bottom-K
//   training samples, so the cost is bounded.
//   Two consecutive places whose best places are neighbours in the map are
//   sequence evidence a single place's score does not have: at night or
//   from the other side of a path every score falls (a night place's g is
//   mostly ρ, the SVMs rarely vote), the true place's too, but a wrong
//   place rarely continues the path the previous place's best started.
//   The first place of such a path is still learned (a duplicate, never a
//   false merge); the path carries on through the following ones. For
//   memories beyond exact_walk_max_places the places within sequence_hops
//   links of path_place_id join the candidate index's candidates, so the
//   cost per place stays bounded.
//   The band rule (band_threshold finite; off in this struct and in maps
//   stored before it; on in the map defaults, core/pipeline_options.cc):
//   when rules 1-2 declined, the frames decide. D's frames, in
//   stream order, are aligned SeqSLAM-style (core/sequence_band.h: the
//   mean ρ per frame along a diagonal band of slope 0.8, 1 or 1.25) with
//   the stored frames, in stored order, of the 3 best places by g, of their
//   neighbours and of the place the robot just left (at most 8 places). Each
//   place gets its best band; D is recognised as the place w of the highest
//   band when
//     a. the band holds at least band_fraction of D's frames inside w (a
//        majority: the revisit is at w, not one place on, where the
//        false recognitions along a route are);
//     b. its score > band_threshold;
//     c. it beats every other compared place's best band by band_margin
//        (a place shorter than the majority competes with all its
//        frames; the place the robot just left competes but never wins,
//        rule 3).
//   w need not be g's best place: a place mean can favour a neighbour whose
//   frames do not line up. Why: a single frame's best match across
//   light or a lateral shift is right for about half of the frames, the
//   best match along a band of 10-20 frames for 94-99.5 % (EVALUATION.md,
//   "Sequence context"); a place mean hides that order. Cost per declined
//   place: at most 32 query frames (a longer place is strided) x the first
//   64 stored frames x 8 places ρ_S evaluations, typically ~15 x 15 x 6.
// Why: a false recognition merges two different places of a shared map for
// good, a missed one only learns a duplicate. The tree walk commits to a
// branch on the mean of many places, so one wrong turn near the root makes
// a near-miss recognise nothing (or the wrong leaf), and it has no notion of
// how far the winner stands above the others. Aliased places (the corridors
// of one building) score alike, and only the margin tells them from a true
// revisit (EVALUATION.md, "Decisions").
//
// Topological neighbours: when a place is learned or recognised right after
// the robot was in place p (ObserveContext), the two places are linked both
// ways (LearnedPlace::neighbours; persisted). Links never change a score;
// they only relax rule 2's margin (and, with the path rule, rule 1's
// threshold) along the robot's path, and, with the band rule, choose the
// places whose frames are compared.
//
// Shift-tolerant ρ: with view_column_length > 0 and max_column_shift > 0 every
// ρ above (walk, leaf, subplace, merge) is core/shifted_correlation.h's ρ_S,
// the correlation maximised over sideways displacements of the place view by
// up to max_column_shift columns (a robot a metre to the side of the one that
// learned the place). The candidate index still proposes by rigid ρ.
//
// Merges are irreversible: a recognised place's frames join the learned
// place's and no operation splits them again.
//
// Feature scaling for the SVMs: one per-map affine map x' = (x - lo)/(hi - lo)
// with lo/hi the smallest/largest descriptor value of the first learned place,
// frozen from then on (the original scaled by one global min/max to [0, 1]
// before every training). It keeps γ meaningful — with γ = 1 two frames whose
// scaled distance² is 1 get kernel e^-1 — and, being fixed, keeps models
// comparable as the map grows.
//
// Large memories (beyond the thesis's ~20 places):
//  * Training sets are capped: a node trains on a deterministic bottom-K sample
//    (K = max_training_vectors) of its member frames — each frame has a fixed
//    pseudo-random priority hash(leaf, frame) and a node keeps the K frames of
//    smallest priority (the union of its children's samples, cut to K). A node
//    with <= K frames trains on all of them (the thesis), and a node is
//    retrained only when its sample changed, so most of a long path above a
//    new leaf keeps its model.
//  * With more than exact_walk_max_places places (default 64), recognition
//    does not walk from the root (single-linkage trees chain, so the walk would
//    be nearly linear): a CandidateIndex (random projection of standardised
//    means) proposes candidate_count places, they are re-ranked by the exact
//    Σ_j w_j ρ, and the best verified_candidates are confirmed bottom-up with
//    the walk's own test on the confirm_levels lowest levels of their path
//    (g > τ_r at the leaf and each ancestor, and each beats its sibling). The
//    best confirmed leaf wins. Up to exact_walk_max_places places, behaviour
//    is exactly the thesis walk.
//  * Learning cost: the tree insertion computes only the exact distances
//    that can change the hierarchy (core/leaf_anchors.h), then every ancestor
//    of the new leaf gets its mean and sample refreshed (single-linkage trees
//    are deep: ~2 200 ancestors at 100 000 places) and those whose sample
//    changed retrain — usually ~15, rarely hundreds (the tail of learn time).
//
// Bounded retraining (node_retrain_budget >= 0; -1, every changed node at
// once as in the thesis, is the default). Learn and merge still refresh every
// ancestor's mean and sample exactly, and:
//   1. retrain at most node_retrain_budget internal-node SVMs: first their
//      own path's nodes whose sample changed, bottom-up, then pending ones,
//      lowest key first (leaf and subplace models are never deferred);
//   2. a changed node not retrained keeps its old model and is stale
//      (InternalNode::stale, persisted) until a later learn, merge or
//      RetrainPending() trains it on its sample of then (once, however
//      often the sample changed);
//   3. a node that is not stale has its current sample's model, so with
//      nothing pending the memory is byte for byte the unbudgeted one;
//   4. no decision rests on a stale model: kBestPlace reads no internal-node
//      model, so decides as without a budget; kTreeWalk recognises nothing
//      when it scored a stale node (Recognition::stale_model), so it only
//      recognises what the unbudgeted memory would (a duplicate, never a
//      merge).
//   Why: one learn in ~200 puts its frames into hundreds of ancestors'
//   samples, and retraining them all makes the slowest learns (0.1-0.5 s at
//   10^5 places, BENCHMARKS.md). The budget must exceed the mean changed
//   samples per learn (≈ 20 there: 32 keeps up, 16 does not), or the
//   backlog (pending_retrains()) grows.
//
// Determinism: the same options and the same sequence of calls give the same
// tree, models, decisions and ToProto() bytes (no clocks, no global RNG).
//
// Thread-safety: a plain value; const methods (Recognize, accessors, ToProto)
// may run concurrently; mutators need exclusive access.
#ifndef TOPOS_CORE_PLACE_MEMORY_H_
#define TOPOS_CORE_PLACE_MEMORY_H_

#include <cmath>
#include <cstdint>
#include <limits>
#include <set>
#include <span>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "core/candidate_index.h"
#include "core/detected_place.h"
#include "core/frame_features.h"
#include "core/one_class_svm.h"
#include "core/place_tree.h"
#include "core/slink.h"
#include "topos/v1/memory_state.pb.h"

namespace topos {

// How a detected place is matched against the learned ones (header comment).
enum class RecognitionRule {
  kTreeWalk = 0,   // the thesis's root-to-leaf walk
  kBestPlace = 1,  // the best-scoring place, if it wins by a margin
};

struct PlaceMemoryOptions {
  // τ_r: recognise only while g > τ_r (thesis Table 2.3).
  double recognition_threshold = 1.8;
  RecognitionRule rule = RecognitionRule::kTreeWalk;
  // kBestPlace: how far the best place's g must stand above the runner-up's,
  // and the same when the best place neighbours the previous place. Finite,
  // >= 0; sequence_margin <= recognition_margin.
  double recognition_margin = 0.0;
  double sequence_margin = 0.0;
  // kBestPlace: "neighbour" in rule 2 means within this many links (>= 1):
  // a revisit place may span two learned places, so the next one is two
  // links on, and a missed place adds a link.
  int sequence_hops = 1;
  // kBestPlace's path rule (header comment): the threshold that replaces τ_r
  // when the best place continues the robot's path. Finite or +inf; >= τ_r
  // (the default, +inf) turns the rule off.
  double path_threshold = std::numeric_limits<double>::infinity();
  // How many consecutive earlier places the path must hold (>= 1).
  int path_length = 1;
  // In [0, 1]; 0: no frame vote.
  double path_vote_fraction = 0.0;
  // kBestPlace's band rule (header comment): the band score a sequence-
  // verified place must exceed (finite, or +inf: off, the default), the
  // margin over every other compared place (finite, >= 0) and the fraction
  // of the place's frames the band must hold inside it (in (0, 1]).
  double band_threshold = std::numeric_limits<double>::infinity();
  double band_margin = 0.0;
  double band_fraction = 0.5;
  // kBestPlace's evidence checks on a recognition by rules 1-2
  // (place_memory_best_place.cc): the SVM vote Σ_j w_j η_j (in [0, 1]; 0:
  // off, this struct's default; the map default is 0.01, MapConfig
  // memory.min_own_place_svm_votes) a place the observing robot contributed
  // to needs — applied in Observe only, Recognize has no robot — and the
  // band veto (the best band, with band_fraction of D's frames inside, must
  // be the best place's; off, not in MapConfig).
  double min_own_place_svm_votes = 0.0;
  bool band_veto = false;
  // Shift-tolerant ρ (core/shifted_correlation.h): values per column of the
  // place view and the largest shift in columns. 0 / 0 = the thesis's rigid
  // ρ. view_column_length must divide descriptor_length into more than
  // max_column_shift columns.
  int view_column_length = 0;
  int max_column_shift = 0;
  // SVM parameters: ν = 0.1 (the original's 0.9 cannot reach τ_r, see
  // OneClassSvmParams), γ = 1 on the scaled features.
  OneClassSvmParams svm;
  // Learn without recognising while fewer places are known (original: 3).
  int min_places_for_recognition = 3;
  // Cap on every SVM's training set (bottom-K sample, see above).
  int max_training_vectors = 64;
  // Up to this many places, recognition is exactly the thesis's walk.
  int exact_walk_max_places = 64;
  // Large memories: flat candidates, how many get the SVM confirmation, and
  // how many path levels above the leaf are checked.
  int candidate_count = 16;
  int verified_candidates = 4;
  int confirm_levels = 2;
  int projection_dimension = 32;
  // Descriptor length every frame must have.
  int descriptor_length = kBubbleDescriptorLength;
  // Bounded retraining (header comment): internal-node SVMs retrained per
  // learn or merge at most (>= 0), or -1: every changed node at once.
  int node_retrain_budget = -1;

  // OK, or INVALID_ARGUMENT naming the offending field.
  absl::Status Validate() const;
  // Whether the path rule can relax anything.
  bool path_rule() const {
    return rule == RecognitionRule::kBestPlace && path_threshold < recognition_threshold;
  }
  // Whether the band rule can recognise anything.
  bool band_rule() const {
    return rule == RecognitionRule::kBestPlace && std::isfinite(band_threshold);
  }
};

// A frame of a learned place: (leaf index, frame index inside the place).
struct FrameRef {
  uint32_t leaf = 0;
  uint32_t frame = 0;
  bool operator==(const FrameRef&) const = default;
};

// A one-class SVM whose support vectors are learned frames.
struct FrameSvm {
  std::vector<FrameRef> support;
  std::vector<double> coefficients;
  double rho = 0.0;
  bool operator==(const FrameSvm&) const = default;
};

struct LearnedSubplace {
  std::vector<int> frames;  // indices into LearnedPlace frames, ascending
  std::vector<float> mean;
  FrameSvm model;
};

struct LearnedPlace {
  uint64_t id = 0;
  int leaf = 0;
  std::vector<uint64_t> frame_ids;
  std::vector<float> descriptors;  // frame-major, frame_count() x dimension
  std::vector<float> mean;         // current mean of all frames
  std::vector<LearnedSubplace> subplaces;
  FrameSvm model;
  std::vector<std::string> robot_ids;  // contributing robots, first-contribution order
  // Ids of the places a robot went to or came from directly (both ways,
  // ascending, never the place itself).
  std::vector<uint64_t> neighbours;

  int frame_count() const { return static_cast<int>(frame_ids.size()); }
};

// An internal tree node's derived state.
struct InternalNode {
  std::vector<float> mean;  // frame-count weighted
  int64_t frame_count = 0;
  std::vector<FrameRef> sample;  // bottom-K training sample, by priority
  FrameSvm model;
  // The model was trained on an older sample; its retrain is pending.
  bool stale = false;
};

struct RecognitionStep {
  TreeNode node;
  double score = 0.0;  // g_node(D)
};

struct Recognition {
  bool recognized = false;
  uint64_t place_id = 0;  // 0 unless recognised
  int subplace = -1;      // s*, index into the place's subplaces
  double score = 0.0;     // f_{s*}(D) if recognised, else the last g evaluated
  // kBestPlace: the best place (recognised or not) with its g, and the
  // runner-up's g (-inf with fewer than two candidates); 0 / 0 otherwise.
  uint64_t best_place_id = 0;
  double best_score = 0.0;
  double runner_up_score = 0.0;
  // kBestPlace: the best place's g split into its ρ part Σ_j w_j ρ_j (the
  // rest of best_score is the SVMs' vote Σ_j w_j η_j); 0 otherwise.
  double best_correlation = 0.0;
  // kBestPlace with the path rule: the best place is a step along the path
  // of ObserveContext (a neighbour of path_place_id, no step back), and
  // whether that path was long enough for the relaxed threshold and margin.
  bool on_path = false;
  bool path_relaxed = false;
  // kBestPlace with the band rule, when rules 1-2 declined: the place of
  // the best band (0 if no place could hold the majority), its score and
  // the best other band's (-inf for none); by_band: recognised by it.
  uint64_t band_place_id = 0;
  double band_score = 0.0;
  double band_runner_up_score = 0.0;
  bool by_band = false;
  // kBestPlace: rules 1-2 accepted the best place and an evidence check
  // (min_view_correlation, band_veto) declined it.
  bool evidence_declined = false;
  // Top-down chosen nodes with their g (the last one failed τ_r if not
  // recognised). For large memories: the confirmed levels of the winner.
  std::vector<RecognitionStep> path;
  bool used_candidate_search = false;
  // kTreeWalk: a stale node was scored, so nothing is recognised (rule 4).
  bool stale_model = false;
};

// What the caller knows about the robot's path (kBestPlace rules 2-3, and
// the topological links).
struct ObserveContext {
  // The place the same robot stream was in just before this one (learned or
  // recognised), 0 for none (a new stream, or after a gap). An unknown id is
  // INVALID_ARGUMENT.
  uint64_t previous_place_id = 0;
  // The path rule: the previous decision's Decision::path_place_id (0 for
  // none, a new stream, or after a gap). An unknown id is INVALID_ARGUMENT.
  uint64_t path_place_id = 0;
  // The rest of the previous decision's path (Decision::path_from_id and
  // path_length); ignored without path_place_id.
  uint64_t path_from_id = 0;
  int path_length = 0;
};

enum class DecisionKind { kLearned, kRecognized };

struct Decision {
  DecisionKind kind = DecisionKind::kLearned;
  uint64_t place_id = 0;
  int subplace = -1;  // recognised: s*; learned: 0
  double score = 0.0;
  Recognition recognition;
  // For the next ObserveContext::path_place_id, with the path rule on
  // (0 otherwise, and from Learn and Merge): the place recognised, or, when
  // the place was learned, its best place if that scored above
  // path_threshold; 0 when neither. path_from_id: the path place before it
  // (0 if this place starts the path); path_length: the places on the path
  // up to this one.
  uint64_t path_place_id = 0;
  uint64_t path_from_id = 0;
  int path_length = 0;
  // Records to persist: these places' and nodes' PlaceRecord()/NodeRecord()
  // changed (nodes: SLINK entry or model).
  std::vector<uint64_t> changed_places;
  std::vector<int> changed_nodes;
};

class PlaceMemory {
 public:
  static absl::StatusOr<PlaceMemory> Create(const PlaceMemoryOptions& options);

  // Query only; nothing changes. INVALID_ARGUMENT for a bad DetectedPlace
  // or context. Not recognised while size() < min_places_for_recognition.
  absl::StatusOr<Recognition> Recognize(const DetectedPlace& place,
                                        const ObserveContext& context = {}) const;

  // Recognise-or-learn and apply (learn only while size() <
  // min_places_for_recognition), then link the decided place with
  // context.previous_place_id. A recognition merges `place` into the learned
  // place for good. On error the memory is unchanged.
  absl::StatusOr<Decision> Observe(const DetectedPlace& place, std::string_view robot_id,
                                   const ObserveContext& context = {});

  // Learns `place` as a new place (id = next id, from 1), linked with
  // context.previous_place_id.
  absl::StatusOr<Decision> Learn(const DetectedPlace& place, std::string_view robot_id,
                                 const ObserveContext& context = {});

  // Merges `place` into learned place `place_id`: each query subplace joins
  // its best learned subplace (by ρ + η) if that exceeds τ_r, else becomes a
  // new subplace. NOT_FOUND for an unknown id.
  absl::StatusOr<Decision> Merge(uint64_t place_id, const DetectedPlace& place,
                                 std::string_view robot_id);

  // Learns many places at once, exactly as successive Learn() calls and a
  // RetrainPending(-1) would (no recognition). `hierarchy`, if given, must
  // be the SLINK hierarchy of the places' means in this order (e.g. computed
  // in exact low-dimensional coordinates by a benchmark); otherwise it is
  // computed here, O(N² d).
  absl::Status BulkLearn(const std::vector<DetectedPlace>& places, std::string_view robot_id,
                         const SlinkHierarchy* hierarchy = nullptr);

  int size() const { return static_cast<int>(places_.size()); }
  const PlaceMemoryOptions& options() const { return options_; }
  const std::vector<LearnedPlace>& places() const { return places_; }
  // nullptr for an unknown id.
  const LearnedPlace* place(uint64_t place_id) const;
  const PlaceTree& tree() const { return tree_; }
  const InternalNode& node(int key) const { return nodes_[key]; }
  // Mean of a node (leaf: the place's current mean).
  std::span<const float> NodeMean(TreeNode node) const;
  // Number of SVM trainings performed since creation or restore.
  int64_t training_count() const { return training_count_; }
  // Bounded retraining: retrains up to max_nodes (-1: all) stale nodes,
  // lowest key first, and returns their keys (their NodeRecord changed).
  std::vector<int> RetrainPending(int max_nodes);
  int pending_retrains() const { return static_cast<int>(pending_.size()); }
  // Sets node_retrain_budget (only when retrains happen); INVALID_ARGUMENT < -1.
  absl::Status SetNodeRetrainBudget(int budget);
  // Approximate resident bytes of the memory's state.
  size_t MemoryBytes() const;

  // Serialised forms. PlaceRecord/NodeRecord are the per-record pieces of
  // ToProto(); FromProto validates everything (INVALID_ARGUMENT /
  // DATA_LOSS naming the field) and rebuilds the derived state.
  topos::v1::MemoryState ToProto() const;
  absl::StatusOr<topos::v1::LearnedPlaceRecord> PlaceRecord(uint64_t place_id) const;
  absl::StatusOr<topos::v1::TreeNodeRecord> NodeRecord(int key) const;
  static absl::StatusOr<PlaceMemory> FromProto(const topos::v1::MemoryState& state);
  // FromProto one record at a time (defined below the class).
  class Restorer;

 private:
  struct Query;  // a validated, preprocessed DetectedPlace

  explicit PlaceMemory(const PlaceMemoryOptions& options);

  // Mean of the given frames of a frame-major descriptor array (the one
  // formula used everywhere, so restored state is bit-identical).
  static std::vector<float> MeanOfFrames(const std::vector<float>& descriptors, int dimension,
                                         std::span<const int> frames);

  absl::StatusOr<Query> PrepareQuery(const DetectedPlace& place) const;
  absl::Status CheckContext(const ObserveContext& context) const;
  Recognition RecognizeQuery(const Query& query, const ObserveContext& context) const;
  Recognition WalkFromRoot(const Query& query) const;
  Recognition SearchCandidates(const Query& query) const;
  // The candidate index's candidate_count leaves for `query`.
  std::vector<int> CandidateLeaves(const Query& query) const;
  // kBestPlace (place_memory_best_place.cc).
  Recognition BestPlace(const Query& query, const ObserveContext& context) const;
  // The band rule (place_memory_band.cc): `scored` holds (g, leaf) of every
  // candidate of rules 1-2 (the previous place left out); recognises into
  // `out` or leaves it as it is, with the band's diagnostics.
  void BandRule(const Query& query, std::vector<std::pair<double, int>> scored, int previous_leaf,
                Recognition* out) const;
  // The alignment both the band rule and the band veto use: the leaf of
  // the best band that holds band_fraction of D's frames (-1 for none),
  // with its diagnostics written into `out`.
  int BestBandPlace(const Query& query, std::vector<std::pair<double, int>> scored,
                    int previous_leaf, Recognition* out) const;
  // Links places a and b (ids; no-op when equal, 0 or already linked);
  // appends the ids whose records changed to `changed`.
  void Link(uint64_t a, uint64_t b, std::vector<uint64_t>* changed);
  // Whether place `to` is at most `hops` links from place `from` (ids).
  bool WithinLinks(uint64_t from, uint64_t to, int hops) const;
  // The fraction of the query's frames whose best-matching frame among the
  // training samples of `leaf` and its neighbours is one of `leaf`'s.
  double FrameVoteFraction(const Query& query, int leaf) const;
  // The leaves of the places one to `hops` links from place `from` (an id).
  std::vector<int> LeavesWithinLinks(uint64_t from, int hops) const;
  // ρ of a query subplace with a node mean whose standardised form is z
  // (core/shifted_correlation.h's ρ_S when the options ask for shifts).
  double ViewCorrelation(const Query& query, int query_subplace, std::span<const float> mean,
                         std::span<const double> z) const;
  // g_node(D), f_l(D) and their pieces; g = correlation + votes, the
  // weighted ρ and the weighted SVM acceptance η.
  struct ScoreParts {
    double correlation = 0.0;
    double votes = 0.0;
  };
  double NodeScore(const Query& query, TreeNode node) const;
  ScoreParts NodeScoreParts(const Query& query, TreeNode node) const;
  double SubplaceScore(const Query& query, int query_subplace, std::span<const float> mean,
                       const std::vector<double>& z, const FrameSvm& model) const;
  void FinishAtLeaf(const Query& query, int leaf, Recognition* out) const;
  double AcceptedFraction(const FrameSvm& model, const Query& query, int query_subplace) const;

  Decision LearnQuery(const Query& query, std::string_view robot_id);
  Decision MergeQuery(int leaf, const Query& query, std::string_view robot_id);

  // Derived-state maintenance.
  void FreezeScale(const Query& query);
  std::vector<FrameRef> LeafSample(int leaf) const;
  std::vector<FrameRef> SubplaceSample(int leaf, int subplace) const;
  const std::vector<FrameRef>& SampleOf(TreeNode node) const;
  int64_t FrameCountOf(TreeNode node) const;
  // Recomputes mean and sample of internal node `key`; if the sample changed
  // (or `force`) retrains it while *budget != 0 (-1: unlimited; else
  // decremented), else marks it stale. Returns whether the sample changed.
  // The second form is given the node's children (tree_.Children(key)).
  bool RefreshInternal(int key, bool force, int* budget);
  bool RefreshInternal(int key, TreeNode left, TreeNode right, bool force, int* budget);
  // Spends what is left of a learn's or merge's budget on pending nodes and
  // adds their keys to `changed` (once each).
  void SpendBudgetOnPending(int budget, std::vector<int>* changed);
  bool IsStale(TreeNode node) const { return !node.is_leaf && nodes_[node.index].stale; }
  // Recomputes mean and frame count of internal node `key` from its children
  // and returns (writes) its bottom-K sample (not stored).
  std::vector<FrameRef> DeriveInternal(int key);
  void DeriveInternal(int key, TreeNode left, TreeNode right, std::vector<FrameRef>* sample);
  // Cache prefetches for a coming RefreshInternal(key, left, ...): the
  // structs first, their arrays once the structs have arrived.
  void PrefetchStructs(int key, TreeNode left) const;
  void PrefetchData(int key, TreeNode left) const;
  // Trains a model on `sample` (counted in training_count()).
  FrameSvm Train(const std::vector<FrameRef>& sample);
  void RefreshLeafModels(int leaf, const std::vector<int>& changed_subplaces, bool force);
  Eigen::MatrixXd GatherScaled(const std::vector<FrameRef>& refs) const;
  std::span<const float> Frame(FrameRef ref) const;

  PlaceMemoryOptions options_;
  bool scale_frozen_ = false;
  double scale_low_ = 0.0;
  double scale_high_ = 1.0;
  std::vector<LearnedPlace> places_;
  std::vector<std::vector<FrameRef>> leaf_samples_;  // per leaf, bottom-K of its frames
  std::vector<InternalNode> nodes_;                  // by internal key
  PlaceTree tree_;
  CandidateIndex index_;
  int64_t training_count_ = 0;
  std::set<int> pending_;  // keys of the stale nodes
  // Learning's reusable buffer; not state.
  struct Scratch {
    std::vector<FrameRef> sample;
    std::vector<TreeNode> lefts;
  };
  Scratch scratch_;
};

// Rebuilds a memory from its records one at a time, with FromProto's checks
// and result (FromProto is Begin, AddPlace for each place, AddNode for each
// node, Finish), so a caller reading records from a store never holds them
// all parsed at once: a map of 10^5 places is about 1.5 GB of records
// (BENCHMARKS.md, "Cold start"). Errors are FromProto's INVALID_ARGUMENT
// naming the field; a count that disagrees with next_place_id is reported by
// AddPlace (too many) or Finish (too few). Thread-compatible.
class PlaceMemory::Restorer {
 public:
  // `header`: format, options, scale and next_place_id (its places and
  // nodes are ignored).
  static absl::StatusOr<Restorer> Begin(const topos::v1::MemoryState& header);
  // The next place, in leaf order (leaf_index 0, 1, ...).
  absl::Status AddPlace(const topos::v1::LearnedPlaceRecord& record);
  // The next tree node, in key order, after every place.
  absl::Status AddNode(const topos::v1::TreeNodeRecord& record);
  absl::StatusOr<PlaceMemory> Finish() &&;

 private:
  explicit Restorer(PlaceMemory memory) : memory_(std::move(memory)) {}

  PlaceMemory memory_;
  uint64_t next_place_id_ = 1;
  // Models refer to frames of any place: checked once every place is in.
  struct PendingModels {
    topos::v1::OneClassSvmState place;
    std::vector<topos::v1::OneClassSvmState> subplaces;
  };
  std::vector<PendingModels> place_models_;
  std::vector<int> frame_counts_;
  std::vector<float> anchors_;
  std::vector<topos::v1::TreeNodeRecord> nodes_;
};

}  // namespace topos

#endif  // TOPOS_CORE_PLACE_MEMORY_H_
