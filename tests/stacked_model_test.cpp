// Deep (stacked) networks (issmpc/stacked_model.h, docs/models.md#deep-networks): the deep_lstm and
// deep_gru model plugins are the documented cascade (layer ℓ > 1 fed the next state of the layer
// below), their BPTT gradient and forward-sensitivity Jacobian agree with central differences through
// two and three layers of mixed sizes, the certificate is per layer (u_max = 1 above the first
// layer), model files round-trip, and bad shapes are InputErrors.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "issmpc/error.h"
#include "issmpc/files.h"
#include "issmpc/model.h"
#include "issmpc/model_file.h"
#include "issmpc/rng.h"
#include "issmpc/stacked_model.h"
#include "test_util.h"

namespace issmpc {
namespace {

using RowMajor = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;

Eigen::MatrixXd RandomMatrix(int rows, int cols, std::uint64_t seed, double scale = 1.0) {
  Rng rng(seed);
  Eigen::MatrixXd m(rows, cols);
  for (int r = 0; r < rows; ++r)
    for (int c = 0; c < cols; ++c) m(r, c) = rng.Uniform(-scale, scale);
  return m;
}

std::unique_ptr<RecurrentModel> Make(const std::string& cls, int nu, int ny, std::vector<int> layers,
                                     std::uint64_t seed = 7) {
  auto m = test::BuildRegistry().CreateWithDefaults<RecurrentModel>(cls);
  ModelShape shape;
  shape.nu = nu;
  shape.ny = ny;
  shape.layers = std::move(layers);
  m->Initialize(shape, seed);
  return m;
}

Eigen::VectorXd Params(const RecurrentModel& m) {
  Eigen::VectorXd theta(m.num_params());
  m.GetParams(theta);
  return theta;
}

bool BitEqual(const Eigen::MatrixXd& a, const Eigen::MatrixXd& b) {
  return a.rows() == b.rows() && a.cols() == b.cols() && (a.array() == b.array()).all();
}

struct Shape {
  const char* cls;
  int nu, ny;
  std::vector<int> layers;
};

class StackDerivatives : public ::testing::TestWithParam<Shape> {};

// The loss gradient (BPTT through the layers) and the residual Jacobian (forward sensitivities
// through the layers) against central differences in every entry of θ. h = 1e-6: truncation and
// rounding errors ≈ 1e-10 relative, a wrong term is off by O(1).
TEST_P(StackDerivatives, MseGradientAndResidualJacobianMatchCentralDifferences) {
  const Shape& s = GetParam();
  auto m = Make(s.cls, s.nu, s.ny, s.layers);
  const int T = 25, washout = 4, P = m->num_params(), R = (T - washout) * s.ny;
  const Eigen::MatrixXd u = RandomMatrix(T, s.nu, 1), y = RandomMatrix(T, s.ny, 2, 0.5);
  const Eigen::VectorXd chi0 = RandomMatrix(m->state_dim(), 1, 3, 0.3).col(0);
  auto eval = m->MakeSequenceEvaluator();
  Eigen::VectorXd grad = Eigen::VectorXd::Zero(P), res(R), rp(R), rm(R);
  RowMajor J(R, P);
  const double mse = eval->Mse(u, y, washout, chi0, &grad);
  eval->Residuals(u, y, washout, chi0, res.data(), J.data());
  EXPECT_NEAR(res.squaredNorm() / R, mse, 1e-13 * (1 + mse));
  // Residuals without the Jacobian and the free run give the same residuals.
  eval->Residuals(u, y, washout, chi0, rp.data(), nullptr);
  EXPECT_TRUE(BitEqual(rp, res));
  const Eigen::MatrixXd sim = m->Simulate(u, chi0);
  for (int k = washout; k < T; ++k)
    for (int r = 0; r < s.ny; ++r) EXPECT_NEAR(res[(k - washout) * s.ny + r], sim(k, r) - y(k, r), 1e-14);
  const Eigen::VectorXd theta = Params(*m);
  constexpr double h = 1e-6;
  double worst_g = 0, worst_j = 0;
  for (int k = 0; k < P; ++k) {
    Eigen::VectorXd tp = theta, tm = theta;
    tp[k] += h;
    tm[k] -= h;
    m->SetParams(tp);
    const double fp = eval->Mse(u, y, washout, chi0, nullptr);
    eval->Residuals(u, y, washout, chi0, rp.data(), nullptr);
    m->SetParams(tm);
    const double fm = eval->Mse(u, y, washout, chi0, nullptr);
    eval->Residuals(u, y, washout, chi0, rm.data(), nullptr);
    worst_g = std::max(worst_g, std::abs(grad[k] - (fp - fm) / (2 * h)) / (1 + grad.cwiseAbs().maxCoeff()));
    worst_j = std::max(worst_j, ((rp - rm) / (2 * h) - J.col(k)).cwiseAbs().maxCoeff() / (1 + J.cwiseAbs().maxCoeff()));
  }
  m->SetParams(theta);
  EXPECT_LT(worst_g, 1e-7);
  EXPECT_LT(worst_j, 1e-7);
}

TEST_P(StackDerivatives, StepJacobiansMatchCentralDifferences) {
  const Shape& s = GetParam();
  auto m = Make(s.cls, s.nu, s.ny, s.layers);
  const int d = m->state_dim();
  const Eigen::VectorXd chi = RandomMatrix(d, 1, 4, 0.5).col(0), u = RandomMatrix(s.nu, 1, 5).col(0);
  Eigen::VectorXd next(d), plus(d), minus(d);
  Eigen::MatrixXd A(d, d), B(d, s.nu);
  m->StepJacobians(chi, u, next, A, B);
  constexpr double h = 1e-6;
  for (int j = 0; j < d + s.nu; ++j) {
    Eigen::VectorXd cp = chi, cm = chi, up = u, um = u;
    if (j < d) {
      cp[j] += h;
      cm[j] -= h;
    } else {
      up[j - d] += h;
      um[j - d] -= h;
    }
    m->Step(cp, up, plus);
    m->Step(cm, um, minus);
    const Eigen::VectorXd fd = (plus - minus) / (2 * h);
    EXPECT_LT((fd - (j < d ? A.col(j) : B.col(j - d))).cwiseAbs().maxCoeff(), 1e-8) << "column " << j;
  }
}

INSTANTIATE_TEST_SUITE_P(Stacks, StackDerivatives,
                         ::testing::Values(Shape{"deep_lstm", 2, 2, {3, 2}}, Shape{"deep_lstm", 1, 2, {2, 3, 2}},
                                           Shape{"deep_gru", 2, 2, {3, 2}}, Shape{"deep_gru", 1, 2, {2, 3, 2}}),
                         [](const ::testing::TestParamInfo<Shape>& info) {
                           return std::string(info.param.cls) + "_" + std::to_string(info.param.layers.size()) +
                                  "_layers";
                         });

// The stack is the cascade of docs/models.md: layer 2 of a deep_lstm is an lstm fed layer 1's ξ⁺ (not
// ξ), and y = C ξ² + b_y; the same for deep_gru with x⁺ and y = C x² + b_y.
void ExpectCascade(const std::string& deep, const std::string& single, bool lstm) {
  auto stack = Make(deep, 1, 1, {3, 2}, 17);
  const nlohmann::json w = nlohmann::json::parse(stack->WeightsJson());
  auto l1 = test::BuildRegistry().CreateWithDefaults<RecurrentModel>(single);
  auto l2 = test::BuildRegistry().CreateWithDefaults<RecurrentModel>(single);
  l1->LoadWeights(ModelShape{1, 1, {3}}, w["layers"][0].dump(), "layer 1");
  l2->LoadWeights(ModelShape{3, 1, {2}}, w["layers"][1].dump(), "layer 2");  // fed layer 1's 3 entries of ξ or x
  const std::vector<double> c_row = w["C"][0].get<std::vector<double>>();
  const Eigen::RowVectorXd C = Eigen::Map<const Eigen::RowVectorXd>(c_row.data(), 2);
  const double b_y = w["b_y"][0].get<double>();
  const int d1 = l1->state_dim(), d2 = l2->state_dim();
  Eigen::VectorXd chi1 = Eigen::VectorXd::Zero(d1), chi2 = Eigen::VectorXd::Zero(d2);
  const Eigen::MatrixXd u = RandomMatrix(30, 1, 9);
  const Eigen::MatrixXd y = stack->Simulate(u, Eigen::VectorXd::Zero(d1 + d2));
  for (int k = 0; k < 30; ++k) {
    const Eigen::VectorXd fed2 = lstm ? chi2.tail(2) : chi2;
    EXPECT_NEAR(y(k, 0), C.dot(fed2) + b_y, 1e-14) << deep << " sample " << k;
    l1->Step(chi1, u.row(k).transpose(), chi1);
    const Eigen::VectorXd v = lstm ? Eigen::VectorXd(chi1.tail(3)) : chi1;
    l2->Step(chi2, v, chi2);
  }
}

TEST(StackedModel, IsTheCascadeOfItsLayers) {
  ExpectCascade("deep_lstm", "lstm", true);
  ExpectCascade("deep_gru", "gru", false);
}

// Per-layer certificate: a stack of layers that each certify is δISS; make one layer violate its
// condition and the stack is not, with that layer's residual positive and named.
TEST(StackedModel, CertificateIsPerLayer) {
  for (const char* cls : {"deep_lstm", "deep_gru"}) {
    SCOPED_TRACE(cls);
    auto m = Make(cls, 1, 1, {4, 3}, 5);
    Eigen::VectorXd theta = Params(*m);
    theta *= 0.05;  // small weights: every gate bound near 1/2, every norm small
    m->SetParams(theta);
    const auto& stack = dynamic_cast<const StackedModel&>(*m);
    for (int l = 0; l < 2; ++l) ASSERT_TRUE(stack.layer(l).Certify(1.0).delta_iss) << "layer " << l + 1;
    const ModelCertificate ok = m->Certify(1.0);
    EXPECT_TRUE(ok.delta_iss);
    EXPECT_TRUE((ok.residuals.array() < 0).all());
    // Layer 2 is certified with u_max = 1 whatever the caller's u_max: its input is a state in [−1, 1].
    const ModelCertificate c3 = m->Certify(3.0);
    const ModelCertificate own2 = stack.layer(1).Certify(1.0);
    const int n1 = static_cast<int>(stack.layer(0).Certify(3.0).residuals.size());
    ASSERT_EQ(c3.residuals.size(), n1 + own2.residuals.size());
    EXPECT_TRUE(BitEqual(c3.residuals.tail(own2.residuals.size()), own2.residuals));
    EXPECT_TRUE(BitEqual(c3.residuals.head(n1), stack.layer(0).Certify(3.0).residuals));
    // Layer 2's weights ×60: its residuals turn positive, layer 1's stay.
    theta.segment(stack.param_offset(1), m->num_params() - stack.param_offset(1)) *= 60.0;
    m->SetParams(theta);
    const ModelCertificate bad = m->Certify(1.0);
    EXPECT_FALSE(bad.delta_iss);
    bool named = false;
    for (std::size_t r = 0; r < bad.residual_names.size(); ++r) {
      const std::string& name = bad.residual_names[r];
      EXPECT_EQ(name.rfind(r < static_cast<std::size_t>(n1) ? "layer1." : "layer2.", 0), 0u) << name;
      if (name.rfind("layer1.", 0) == 0) EXPECT_LT(bad.residuals[static_cast<Eigen::Index>(r)], 0) << name;
      if (name.rfind("layer2.", 0) == 0 && bad.residuals[static_cast<Eigen::Index>(r)] > 0) named = true;
    }
    EXPECT_TRUE(named);
    // The stability residuals are the certificate's, and their gradients sit in the layers' blocks of θ.
    Eigen::VectorXd r;
    Eigen::MatrixXd g;
    m->StabilityResiduals(1.0, 0.0, &r, &g);
    EXPECT_TRUE(BitEqual(r, bad.residuals));
    EXPECT_EQ(g.rows(), m->num_params());
    EXPECT_EQ(g.block(stack.param_offset(1), 0, m->num_params() - stack.param_offset(1), n1).cwiseAbs().maxCoeff(), 0);
    EXPECT_EQ(g.block(0, n1, stack.param_offset(1), g.cols() - n1).cwiseAbs().maxCoeff(), 0);
  }
}

TEST(StackedModel, ModelFileRoundTripsAndIsCertifiedPerLayerByTheCli) {
  const std::string dir = test::TempDir("stacked-model");
  for (const char* cls : {"deep_lstm", "deep_gru"}) {
    SCOPED_TRACE(cls);
    ModelFile f;
    f.model_class = cls;
    f.model = Make(cls, 1, 1, {8, 8}, 3);
    f.normalization.u_min = Eigen::VectorXd::Constant(1, 12.5);
    f.normalization.u_max = Eigen::VectorXd::Constant(1, 17.0);
    f.normalization.y_min = Eigen::VectorXd::Constant(1, 5.0);
    f.normalization.y_max = Eigen::VectorXd::Constant(1, 9.0);
    const std::string path = dir + "/" + cls + ".json";
    SaveAnyModelFile(f, path);
    const ModelFile back = LoadAnyModelFile(path, test::BuildRegistry());
    EXPECT_EQ(back.model_class, cls);
    EXPECT_TRUE(back.model->shape() == f.model->shape());
    EXPECT_TRUE(BitEqual(Params(*back.model), Params(*f.model)));
    const Eigen::MatrixXd u = RandomMatrix(40, 1, 8);
    const Eigen::VectorXd chi0 = Eigen::VectorXd::Zero(f.model->state_dim());
    EXPECT_TRUE(BitEqual(back.model->Simulate(u, chi0), f.model->Simulate(u, chi0)));
    const nlohmann::json j = nlohmann::json::parse(ReadFile(path));
    EXPECT_EQ(j["layers"], nlohmann::json::parse("[8, 8]"));
    EXPECT_EQ(j["weights"]["layers"].size(), 2u);
    const std::string cmd = test::CliPath() + " certify " + path + " > " + dir + "/out.txt 2>&1";
    ASSERT_EQ(std::system(cmd.c_str()), 0) << ReadFile(dir + "/out.txt");
    const std::string out = ReadFile(dir + "/out.txt");
    EXPECT_NE(out.find(std::string("class ") + cls), std::string::npos) << out;
    EXPECT_NE(out.find("layer1."), std::string::npos) << out;
    EXPECT_NE(out.find("layer2."), std::string::npos) << out;
  }
}

TEST(StackedModel, BadShapesAndWeightsAreInputErrors) {
  for (const char* cls : {"deep_lstm", "deep_gru"}) {
    SCOPED_TRACE(cls);
    auto m = test::BuildRegistry().CreateWithDefaults<RecurrentModel>(cls);
    EXPECT_THROW(m->Initialize(ModelShape{1, 1, {8}}, 1), InputError);     // one layer: the single-layer class
    EXPECT_THROW(m->Initialize(ModelShape{1, 1, {8, 0}}, 1), InputError);  // an empty layer
    try {
      m->Initialize(ModelShape{1, 1, {8}}, 1);
    } catch (const InputError& e) {
      EXPECT_NE(std::string(e.what()).find("2 to 8 layers"), std::string::npos) << e.what();
    }
    auto two = Make(cls, 1, 1, {3, 2});
    nlohmann::json w = nlohmann::json::parse(two->WeightsJson());
    auto c = test::BuildRegistry().CreateWithDefaults<RecurrentModel>(cls);
    EXPECT_THROW(c->LoadWeights(ModelShape{1, 1, {3, 2, 2}}, w.dump(), "m.json"), InputError);  // 2 layers listed
    EXPECT_THROW(c->LoadWeights(ModelShape{1, 1, {3, 3}}, w.dump(), "m.json"), InputError);     // layer 2 is 2 states
    nlohmann::json bad = w;
    bad["C"] = nlohmann::json::parse("[[1, 2, 3]]");
    try {
      c->LoadWeights(ModelShape{1, 1, {3, 2}}, bad.dump(), "m.json");
      ADD_FAILURE() << "a C of the wrong size loaded";
    } catch (const InputError& e) {
      EXPECT_NE(std::string(e.what()).find("weights.C"), std::string::npos) << e.what();
    }
  }
}

}  // namespace
}  // namespace issmpc
