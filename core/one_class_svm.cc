// GCC 12 reports false -Wmaybe-uninitialized inside its AVX-512 intrinsics when
// Eigen vectorises with -march=native; the warning is not about this code.
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"
#pragma GCC diagnostic ignored "-Wuninitialized"

#include "core/one_class_svm.h"

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <memory>
#include <mutex>

#include "Eigen/Dense"
#include "absl/strings/str_cat.h"
#include "libsvm/svm.h"

namespace topos {
namespace {

void DiscardLibsvmOutput(const char*) {}

void SilenceLibsvm() {
  static std::once_flag once;
  std::call_once(once, [] { svm_set_print_string_function(&DiscardLibsvmOutput); });
}

struct ModelDeleter {
  void operator()(svm_model* model) const { svm_free_and_destroy_model(&model); }
};

}  // namespace

absl::Status OneClassSvmParams::Validate() const {
  if (!(nu > 0.0 && nu <= 1.0)) {
    return absl::InvalidArgumentError(absl::StrCat("nu must be in (0, 1], got ", nu));
  }
  if (!(gamma > 0.0) || !std::isfinite(gamma)) {
    return absl::InvalidArgumentError(absl::StrCat("gamma must be finite and > 0, got ", gamma));
  }
  if (!(tolerance > 0.0) || !std::isfinite(tolerance)) {
    return absl::InvalidArgumentError(
        absl::StrCat("tolerance must be finite and > 0, got ", tolerance));
  }
  return absl::OkStatus();
}

Eigen::MatrixXd RbfKernel(const Eigen::MatrixXd& a, const Eigen::MatrixXd& b, double gamma) {
  const Eigen::VectorXd a_norms = a.colwise().squaredNorm().transpose();
  const Eigen::RowVectorXd b_norms = b.colwise().squaredNorm();
  Eigen::MatrixXd d2 = -2.0 * (a.transpose() * b);
  d2.colwise() += a_norms;
  d2.rowwise() += b_norms;
  return (-gamma * d2.cwiseMax(0.0)).array().exp().matrix();
}

absl::StatusOr<OneClassSvmModel> TrainOneClassSvm(const Eigen::MatrixXd& samples,
                                                  const OneClassSvmParams& params) {
  if (absl::Status s = params.Validate(); !s.ok()) return s;
  const int count = static_cast<int>(samples.cols());
  if (count == 0 || samples.rows() == 0) {
    return absl::InvalidArgumentError("samples: no training vectors");
  }
  if (!samples.allFinite()) {
    return absl::InvalidArgumentError("samples: non-finite value");
  }
  SilenceLibsvm();

  // PRECOMPUTED kernel rows: [0: serial number (1-based)], [1..count: K], end.
  const Eigen::MatrixXd gram = RbfKernel(samples, samples, params.gamma);
  const int row_length = count + 2;
  std::vector<svm_node> nodes(static_cast<size_t>(count) * row_length);
  std::vector<svm_node*> rows(count);
  std::vector<double> labels(count, 1.0);
  for (int i = 0; i < count; ++i) {
    svm_node* row = &nodes[static_cast<size_t>(i) * row_length];
    rows[i] = row;
    row[0].index = 0;
    row[0].value = i + 1;
    for (int j = 0; j < count; ++j) {
      row[j + 1].index = j + 1;
      row[j + 1].value = gram(i, j);
    }
    row[count + 1].index = -1;
    row[count + 1].value = 0.0;
  }
  svm_problem problem{};
  problem.l = count;
  problem.y = labels.data();
  problem.x = rows.data();

  svm_parameter param{};
  param.svm_type = ONE_CLASS;
  param.kernel_type = PRECOMPUTED;
  param.gamma = params.gamma;
  param.nu = params.nu;
  param.eps = params.tolerance;
  param.cache_size = 16;  // MB; the Gram matrix is small and precomputed
  param.shrinking = 1;
  param.probability = 0;
  param.C = 1;
  param.nr_weight = 0;
  if (const char* error = svm_check_parameter(&problem, &param); error != nullptr) {
    return absl::InternalError(absl::StrCat("libsvm rejected the problem: ", error));
  }
  // The model points into `nodes` (free_sv == 0), so it is freed first.
  std::unique_ptr<svm_model, ModelDeleter> model(svm_train(&problem, &param));
  if (model == nullptr || model->l <= 0 || model->sv_coef == nullptr || model->rho == nullptr) {
    return absl::InternalError("libsvm svm_train produced no model");
  }
  OneClassSvmModel out;
  out.rho = model->rho[0];
  out.support_indices.resize(model->l);
  out.coefficients.resize(model->l);
  for (int k = 0; k < model->l; ++k) {
    // SV[k][0].value is the 1-based serial number of the training vector.
    const int index = static_cast<int>(model->SV[k][0].value) - 1;
    if (index < 0 || index >= count) return absl::InternalError("libsvm returned a bad SV index");
    out.support_indices[k] = index;
    out.coefficients[k] = model->sv_coef[0][k];
  }
  // libsvm lists SVs in training order already; keep the documented order
  // even if a future version does not.
  for (size_t k = 1; k < out.support_indices.size(); ++k) {
    if (out.support_indices[k] <= out.support_indices[k - 1]) {
      return absl::InternalError("libsvm returned support vectors out of order");
    }
  }
  return out;
}

Eigen::VectorXd OneClassDecisionValues(const OneClassSvmModel& model, double gamma,
                                       const Eigen::MatrixXd& support_vectors,
                                       const Eigen::MatrixXd& queries) {
  if (support_vectors.cols() != static_cast<Eigen::Index>(model.coefficients.size()) ||
      (support_vectors.cols() > 0 && support_vectors.rows() != queries.rows())) {
    std::fprintf(stderr, "OneClassDecisionValues: %ld support vectors for %zu coefficients\n",
                 static_cast<long>(support_vectors.cols()), model.coefficients.size());
    std::abort();
  }
  Eigen::VectorXd values = Eigen::VectorXd::Constant(queries.cols(), -model.rho);
  if (model.coefficients.empty() || queries.cols() == 0) return values;
  const Eigen::Map<const Eigen::VectorXd> alpha(
      model.coefficients.data(), static_cast<Eigen::Index>(model.coefficients.size()));
  values.noalias() += RbfKernel(queries, support_vectors, gamma) * alpha;
  return values;
}

}  // namespace topos
