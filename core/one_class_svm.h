// One-class RBF support vector machines (Schölkopf's ν-SVM) for the place
// memory's η votes (thesis eqs. 3.13–3.14).
//
// Training wraps libsvm's C API (svm_train, ONE_CLASS, with a PRECOMPUTED
// RBF Gram matrix computed here with Eigen, so libsvm never copies the 600-d
// vectors into its sparse format). Evaluation never calls libsvm: the model is
// kept as (support-vector indices, coefficients, ρ) and the decision value
//   f(x) = Σ_i α_i exp(-γ ‖sv_i - x‖²) - ρ
// is computed with Eigen. The support vectors themselves are *not* stored in
// the model: they are columns of the training matrix, which the caller owns
// (the place memory shares frames between many models and keeps only
// references). The caller passes them back, in support-index order, to
// evaluate.
//
// Everything here is deterministic: the same training matrix and parameters
// give bit-identical models on the same build.
//
// Thread-safety: the functions are reentrant; libsvm's print hook is
// installed once, process-wide, to silence it.
#ifndef TOPOS_CORE_ONE_CLASS_SVM_H_
#define TOPOS_CORE_ONE_CLASS_SVM_H_

#include <vector>

#include "Eigen/Core"
#include "absl/status/status.h"
#include "absl/status/statusor.h"

namespace topos {

struct OneClassSvmParams {
  // Upper bound on the fraction of training vectors outside the boundary and
  // lower bound on the fraction of support vectors; (0, 1]. The original used
  // 0.9, which leaves ~90% of a place's own frames outside its boundary: on
  // GardensPoint bubble descriptors (tests/core/place_memory_test.cc,
  // DefaultVotesOnRealDescriptors) ν = 0.9 votes η ≈ 0.1 for held-out frames
  // of the same place, so g = ρ + η can never pass τ_r = 1.8. ν = 0.1 votes
  // η = 1.0 for them and 0.05-0.2 for other places.
  double nu = 0.1;
  // RBF width: K(a, b) = exp(-gamma ‖a - b‖²); > 0. The caller scales the
  // vectors (see PlaceMemoryOptions) so that a fixed gamma means something.
  double gamma = 1.0;
  // libsvm's stopping tolerance (svm_parameter::eps); > 0.
  double tolerance = 1e-3;

  // OK, or INVALID_ARGUMENT naming the offending field.
  absl::Status Validate() const;
};

// A trained model. Plain value type.
struct OneClassSvmModel {
  // Column indices of the support vectors in the training matrix, ascending.
  std::vector<int> support_indices;
  // α_i, parallel to support_indices.
  std::vector<double> coefficients;
  double rho = 0.0;

  bool operator==(const OneClassSvmModel&) const = default;
};

// Trains on the columns of `samples` (dimension x count, count >= 1).
// INVALID_ARGUMENT for invalid params, an empty matrix or non-finite values;
// INTERNAL if libsvm rejects the problem or fails.
absl::StatusOr<OneClassSvmModel> TrainOneClassSvm(const Eigen::MatrixXd& samples,
                                                  const OneClassSvmParams& params);

// Decision values f(x) for every column of `queries`. `support_vectors` holds
// the model's support vectors as columns, in support_indices order (so it has
// model.coefficients.size() columns and the same row count as `queries`;
// CHECK-fails otherwise, a programming error).
Eigen::VectorXd OneClassDecisionValues(const OneClassSvmModel& model, double gamma,
                                       const Eigen::MatrixXd& support_vectors,
                                       const Eigen::MatrixXd& queries);

// RBF Gram block exp(-gamma ‖a_i - b_j‖²) between the columns of a and b,
// computed as libsvm does (‖a‖² + ‖b‖² - 2 a·b), clamped at distance 0.
Eigen::MatrixXd RbfKernel(const Eigen::MatrixXd& a, const Eigen::MatrixXd& b, double gamma);

}  // namespace topos

#endif  // TOPOS_CORE_ONE_CLASS_SVM_H_
