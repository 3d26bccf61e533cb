// GCC 12 reports false -Wmaybe-uninitialized inside its AVX-512 intrinsics when
// Eigen vectorises with -march=native.
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"
#pragma GCC diagnostic ignored "-Wuninitialized"

#include "core/one_class_svm.h"

#include <cmath>
#include <memory>
#include <random>
#include <vector>

#include "gtest/gtest.h"
#include "libsvm/svm.h"

namespace topos {
namespace {

// `count` points around `centre` with per-coordinate noise `spread`, as columns.
Eigen::MatrixXd Cluster(int dimension, int count, double centre, double spread, uint32_t seed) {
  std::mt19937 rng(seed);
  std::normal_distribution<double> noise(0.0, spread);
  Eigen::MatrixXd m(dimension, count);
  for (int c = 0; c < count; ++c) {
    for (int r = 0; r < dimension; ++r) m(r, c) = centre + noise(rng);
  }
  return m;
}

void Silent(const char*) {}

// libsvm's own RBF one-class model on the same data, for comparison.
struct LibsvmReference {
  std::vector<std::vector<svm_node>> rows;
  std::vector<svm_node*> pointers;
  std::vector<double> labels;
  svm_problem problem{};
  svm_parameter param{};
  svm_model* model = nullptr;

  LibsvmReference(const Eigen::MatrixXd& samples, const OneClassSvmParams& params) {
    svm_set_print_string_function(&Silent);
    for (int c = 0; c < samples.cols(); ++c) rows.push_back(Nodes(samples.col(c)));
    for (auto& r : rows) pointers.push_back(r.data());
    labels.assign(samples.cols(), 1.0);
    problem.l = static_cast<int>(samples.cols());
    problem.x = pointers.data();
    problem.y = labels.data();
    param.svm_type = ONE_CLASS;
    param.kernel_type = RBF;
    param.gamma = params.gamma;
    param.nu = params.nu;
    param.eps = params.tolerance;
    param.cache_size = 16;
    param.shrinking = 1;
    param.C = 1;
    EXPECT_EQ(svm_check_parameter(&problem, &param), nullptr);
    model = svm_train(&problem, &param);
  }
  ~LibsvmReference() { svm_free_and_destroy_model(&model); }

  static std::vector<svm_node> Nodes(const Eigen::VectorXd& x) {
    std::vector<svm_node> nodes;
    for (int i = 0; i < x.size(); ++i) nodes.push_back({i + 1, x[i]});
    nodes.push_back({-1, 0.0});
    return nodes;
  }

  double Decision(const Eigen::VectorXd& x) const {
    std::vector<svm_node> nodes = Nodes(x);
    double value = 0.0;
    svm_predict_values(model, nodes.data(), &value);
    return value;
  }
};

Eigen::MatrixXd Columns(const Eigen::MatrixXd& m, const std::vector<int>& indices) {
  Eigen::MatrixXd out(m.rows(), static_cast<Eigen::Index>(indices.size()));
  for (size_t i = 0; i < indices.size(); ++i)
    out.col(static_cast<Eigen::Index>(i)) = m.col(indices[i]);
  return out;
}

TEST(OneClassSvmTest, AcceptsInliersAndRejectsFarOutliers) {
  OneClassSvmParams params;
  params.nu = 0.1;
  params.gamma = 0.1;
  const Eigen::MatrixXd train = Cluster(10, 60, 0.0, 0.3, 1);
  absl::StatusOr<OneClassSvmModel> model = TrainOneClassSvm(train, params);
  ASSERT_TRUE(model.ok()) << model.status();
  const Eigen::MatrixXd sv = Columns(train, model->support_indices);

  const Eigen::MatrixXd inliers = Cluster(10, 100, 0.0, 0.3, 2);
  const Eigen::MatrixXd outliers = Cluster(10, 100, 5.0, 0.3, 3);
  const Eigen::VectorXd in_values = OneClassDecisionValues(*model, params.gamma, sv, inliers);
  const Eigen::VectorXd out_values = OneClassDecisionValues(*model, params.gamma, sv, outliers);
  const int accepted = static_cast<int>((in_values.array() > 0).count());
  const int rejected = static_cast<int>((out_values.array() <= 0).count());
  EXPECT_GE(accepted, 75) << "fresh inliers should mostly fall inside (nu = 0.1)";
  EXPECT_EQ(rejected, 100);
}

TEST(OneClassSvmTest, MatchesLibsvmRbfModelAndPredictValues) {
  for (double nu : {0.1, 0.5, 0.9}) {
    OneClassSvmParams params;
    params.nu = nu;
    params.gamma = 0.7;
    const Eigen::MatrixXd train = Cluster(8, 40, 1.0, 0.5, 7);
    absl::StatusOr<OneClassSvmModel> model = TrainOneClassSvm(train, params);
    ASSERT_TRUE(model.ok()) << model.status();
    LibsvmReference reference(train, params);
    ASSERT_NE(reference.model, nullptr);
    ASSERT_EQ(reference.model->l, static_cast<int>(model->support_indices.size())) << "nu " << nu;
    EXPECT_NEAR(reference.model->rho[0], model->rho, 1e-9);
    for (int k = 0; k < reference.model->l; ++k) {
      EXPECT_EQ(reference.model->sv_indices[k] - 1, model->support_indices[k]);
      EXPECT_NEAR(reference.model->sv_coef[0][k], model->coefficients[k], 1e-9);
    }
    const Eigen::MatrixXd queries = Cluster(8, 30, 1.2, 0.8, 8);
    const Eigen::VectorXd values = OneClassDecisionValues(
        *model, params.gamma, Columns(train, model->support_indices), queries);
    for (int c = 0; c < queries.cols(); ++c) {
      EXPECT_NEAR(values[c], reference.Decision(queries.col(c)), 1e-9) << "nu " << nu << " q " << c;
    }
  }
}

TEST(OneClassSvmTest, IsDeterministic) {
  const Eigen::MatrixXd train = Cluster(20, 50, 0.5, 0.2, 11);
  absl::StatusOr<OneClassSvmModel> a = TrainOneClassSvm(train, {});
  absl::StatusOr<OneClassSvmModel> b = TrainOneClassSvm(train, {});
  ASSERT_TRUE(a.ok() && b.ok());
  EXPECT_EQ(*a, *b);
}

TEST(OneClassSvmTest, SingleSampleTrains) {
  const Eigen::MatrixXd train = Cluster(5, 1, 0.0, 1.0, 5);
  absl::StatusOr<OneClassSvmModel> model = TrainOneClassSvm(train, {});
  ASSERT_TRUE(model.ok()) << model.status();
  EXPECT_EQ(model->support_indices, std::vector<int>{0});
}

TEST(OneClassSvmTest, RejectsBadInput) {
  const Eigen::MatrixXd train = Cluster(4, 10, 0.0, 1.0, 9);
  OneClassSvmParams bad_nu;
  bad_nu.nu = 0.0;
  EXPECT_EQ(TrainOneClassSvm(train, bad_nu).status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(TrainOneClassSvm(train, bad_nu).status().message().find("nu"), std::string::npos);
  OneClassSvmParams bad_gamma;
  bad_gamma.gamma = -1.0;
  EXPECT_NE(TrainOneClassSvm(train, bad_gamma).status().message().find("gamma"), std::string::npos);
  EXPECT_EQ(TrainOneClassSvm(Eigen::MatrixXd(4, 0), {}).status().code(),
            absl::StatusCode::kInvalidArgument);
  Eigen::MatrixXd with_nan = train;
  with_nan(2, 3) = std::nan("");
  EXPECT_EQ(TrainOneClassSvm(with_nan, {}).status().code(), absl::StatusCode::kInvalidArgument);
}

}  // namespace
}  // namespace topos
