// The model seam's capabilities (issmpc/model.h): a class gives the core and says what else it offers;
// an entry of a capability it lacks refuses naming the class and the capability, the stages refuse a
// scenario that needs one at validation, and the conformance suite checks what a class claims. The
// class under test is a linear model with the core only (χ⁺ = a χ + B u, y = C χ + b_y), defined here.
#include <gtest/gtest.h>

#include <algorithm>
#include <cstdio>
#include <memory>
#include <stdexcept>
#include <string>
#include <vector>

#include "issmpc/conformance.h"
#include "issmpc/error.h"
#include "issmpc/model.h"
#include "issmpc/model_weights.h"
#include "issmpc/rng.h"
#include "issmpc/runner.h"
#include "issmpc/scenario.h"
#include "test_util.h"

namespace issmpc {
namespace {

/// χ⁺ = 0.5 χ + B u, y = C χ + b_y; θ = [vec(B); vec(C); b_y]. The core only: no capability.
class CoreOnlyModel final : public RecurrentModel {
 public:
  explicit CoreOnlyModel(const Options& /*options*/) {}

 private:
  void Size(const ModelShape& shape) {
    if (shape.layers.size() != 1) throw InputError("core_only: one layer, got " + std::to_string(shape.layers.size()));
    n_ = shape.layers[0];
    B_.setZero(n_, shape.nu);
    C_.setZero(shape.ny, n_);
    b_y_.setZero(shape.ny);
    SetSizes(shape, n_, n_ * shape.nu + shape.ny * n_ + shape.ny);
  }
  void DoInitialize(const ModelShape& shape, std::uint64_t seed) override {
    Size(shape);
    Rng rng(seed, 1);
    for (Eigen::Index k = 0; k < B_.size(); ++k) B_.data()[k] = rng.Uniform(-0.5, 0.5);
    for (Eigen::Index k = 0; k < C_.size(); ++k) C_.data()[k] = rng.Uniform(-0.5, 0.5);
  }
  void DoLoadWeights(const ModelShape& shape, const std::string& weights_json, const std::string& source) override {
    Size(shape);
    const WeightsReader w(weights_json, source);
    B_ = w.Matrix("B", n_, shape.nu);
    C_ = w.Matrix("C", shape.ny, n_);
    b_y_ = w.Vector("b_y", shape.ny);
  }
  std::string DoWeightsJson() const override {
    WeightsWriter w;
    w.Matrix("B", B_);
    w.Matrix("C", C_);
    w.Vector("b_y", b_y_);
    return w.Json();
  }
  void DoGetParams(double* theta) const override {
    std::copy(B_.data(), B_.data() + B_.size(), theta);
    std::copy(C_.data(), C_.data() + C_.size(), theta + B_.size());
    std::copy(b_y_.data(), b_y_.data() + b_y_.size(), theta + B_.size() + C_.size());
  }
  void DoSetParams(const double* theta) override {
    std::copy(theta, theta + B_.size(), B_.data());
    std::copy(theta + B_.size(), theta + B_.size() + C_.size(), C_.data());
    std::copy(theta + B_.size() + C_.size(), theta + B_.size() + C_.size() + b_y_.size(), b_y_.data());
  }
  std::unique_ptr<RecurrentModel> DoClone() const override { return std::make_unique<CoreOnlyModel>(*this); }
  void DoStep(const Eigen::Ref<const Eigen::VectorXd>& chi, const Eigen::Ref<const Eigen::VectorXd>& u,
              Eigen::Ref<Eigen::VectorXd> chi_next) const override {
    chi_next = 0.5 * chi + B_ * u;  // element-wise in χ: aliasing is safe
  }
  void DoStepJacobians(const Eigen::Ref<const Eigen::VectorXd>& chi, const Eigen::Ref<const Eigen::VectorXd>& u,
                       Eigen::Ref<Eigen::VectorXd> chi_next, Eigen::Ref<Eigen::MatrixXd> d_chi,
                       Eigen::Ref<Eigen::MatrixXd> d_u) const override {
    DoStep(chi, u, chi_next);
    d_chi = 0.5 * Eigen::MatrixXd::Identity(n_, n_);
    d_u = B_;
  }
  void DoOutput(const Eigen::Ref<const Eigen::VectorXd>& chi, Eigen::Ref<Eigen::VectorXd> y) const override {
    y = C_ * chi + b_y_;
  }
  void DoOutputMap(Eigen::MatrixXd* c_chi, Eigen::VectorXd* b_y) const override {
    *c_chi = C_;
    *b_y = b_y_;
  }
  std::string DoClassName() const override { return "core_only"; }
  ModelCapabilities DoCapabilities() const override { return {}; }

  int n_ = 0;
  Eigen::MatrixXd B_, C_;
  Eigen::VectorXd b_y_;
};

PluginDescriptor CoreOnlyDescriptor() {
  PluginDescriptor d;
  d.category = PluginCategory::kModel;
  d.name = "core_only";
  d.description = "a linear model with the model seam's core only (tests)";
  return d;
}

/// The build's plugins and core_only.
const PluginRegistry& RegistryWithCoreOnly() {
  static PluginRegistry* registry = [] {
    auto* r = new PluginRegistry();
    r->LoadFolder(ISSMPC_BUILD_PLUGIN_DIR);
    r->Add(CoreOnlyDescriptor(), [](const Options& o) {
      return std::unique_ptr<PluginObject>(static_cast<RecurrentModel*>(new CoreOnlyModel(o)));
    });
    return r;
  }();
  return *registry;
}

std::unique_ptr<RecurrentModel> CoreOnly() {
  auto m = RegistryWithCoreOnly().CreateWithDefaults<RecurrentModel>("core_only");
  m->Initialize(ModelShape{1, 1, {3}}, 7);
  return m;
}

bool Contains(const std::string& text, const std::string& part) { return text.find(part) != std::string::npos; }

TEST(ModelCapabilities, NamesAndSets) {
  const std::vector<ModelCapability> all = ModelCapabilities::All();
  ASSERT_EQ(all.size(), 7u);
  EXPECT_STREQ(ToString(ModelCapability::kCertificate), "certificate");
  EXPECT_STREQ(ToString(ModelCapability::kTrainingPenalty), "training_penalty");
  EXPECT_STREQ(ToString(ModelCapability::kInvariantBox), "invariant_box");
  const ModelCapabilities some{ModelCapability::kStacking, ModelCapability::kCertificate};
  EXPECT_TRUE(some.Has(ModelCapability::kCertificate));
  EXPECT_FALSE(some.Has(ModelCapability::kTrainingPenalty));
  const std::vector<ModelCapability> listed = some.List();  // in the enum's order
  ASSERT_EQ(listed.size(), 2u);
  EXPECT_EQ(listed[0], ModelCapability::kCertificate);
  EXPECT_EQ(listed[1], ModelCapability::kStacking);
}

// A class that describes nothing gets the defaults: a name per entry of χ among them.
TEST(ModelCapabilities, ADescriptionDefaultsToTheStateDimension) {
  const ModelDescription d = CoreOnly()->Description();
  EXPECT_EQ(d.state_names, (std::vector<std::string>{"chi1", "chi2", "chi3"}));
  EXPECT_TRUE(Contains(d.state, "state_dim = 3")) << d.state;
  EXPECT_FALSE(d.certificate_use.empty());
}

TEST(ModelCapabilities, TheInTreeClassesClaimWhatTheyOffer) {
  const PluginRegistry& r = test::BuildRegistry();
  auto lstm = r.CreateWithDefaults<RecurrentModel>("lstm");
  for (ModelCapability c : ModelCapabilities::All()) EXPECT_TRUE(lstm->Has(c)) << ToString(c);
  auto gru = r.CreateWithDefaults<RecurrentModel>("gru");
  EXPECT_TRUE(gru->Has(ModelCapability::kStacking));
  EXPECT_FALSE(gru->Has(ModelCapability::kTerminalWeight));  // the MPC's default ingredient
  auto deep = r.CreateWithDefaults<RecurrentModel>("deep_lstm");
  EXPECT_TRUE(deep->Has(ModelCapability::kCertificate));
  EXPECT_FALSE(deep->Has(ModelCapability::kStacking));  // a stack is no layer of another stack
}

TEST(ModelCapabilities, AnEntryOfAMissingCapabilityRefusesNamingTheClassAndTheCapability) {
  const auto m = CoreOnly();
  EXPECT_EQ(m->Lacks(ModelCapability::kCertificate, "x")
                .find("the model class 'core_only' does not offer the "
                      "capability 'certificate'"),
            0u)
      << m->Lacks(ModelCapability::kCertificate, "x");
  EXPECT_TRUE(Contains(m->Lacks(ModelCapability::kCertificate, "the control stage"), "which the control stage needs"));
  EXPECT_TRUE(Contains(m->Lacks(ModelCapability::kCertificate, "x"), "it offers: the core only"));
  auto expect_refused = [&](const char* capability, auto call) {
    try {
      call();
      ADD_FAILURE() << capability << ": no refusal";
    } catch (const std::logic_error& e) {
      EXPECT_TRUE(Contains(e.what(), "'core_only'") && Contains(e.what(), capability)) << e.what();
    }
  };
  Eigen::VectorXd r, chi(3);
  Rng rng(1, 1);
  expect_refused("certificate", [&] { m->Certify(); });
  expect_refused("training_penalty", [&] { m->StabilityResiduals(1.0, 0.0, &r, nullptr); });
  expect_refused("sequence_evaluator", [&] { m->MakeSequenceEvaluator(); });
  expect_refused("invariant_box", [&] { m->StateBound(); });
  expect_refused("invariant_box", [&] { m->SampleInitialState(1.0, &rng, chi); });
  expect_refused("stacking", [&] { m->Stacking(); });
  // The core works, and the control defaults every class gets: the generic kernel, the default weight.
  m->Step(chi.setZero(), Eigen::VectorXd::Ones(1), chi);
  EXPECT_FALSE(m->MakeHorizonKernel(5)->has_second_order());
  EXPECT_EQ(m->ControlTerminalWeight(Eigen::MatrixXd::Identity(3, 3), 1.0).P_chi.size(), 0);
}

TEST(ModelCapabilities, TheConformanceSuiteSkipsWhatIsNotClaimedAndChecksTheRefusals) {
  CheckTarget t;
  t.registry = &RegistryWithCoreOnly();
  t.make = [] { return std::unique_ptr<PluginObject>(static_cast<RecurrentModel*>(new CoreOnlyModel(Options()))); };
  const ConformanceReport report = RunConformance(PluginCategory::kModel, "core_only", t);
  std::printf("%s", FormatReport(report).c_str());
  EXPECT_TRUE(report.passed());
  int skipped = 0;
  for (const CheckResult& c : report.checks) {
    if (c.status == CheckStatus::kSkipped) ++skipped;
    if (c.name == "capabilities_are_kept") EXPECT_EQ(c.status, CheckStatus::kPassed) << c.message;
  }
  EXPECT_EQ(skipped, 3);  // the sequence, penalty and invariant-box checks
}

TEST(ModelCapabilities, AStageThatNeedsOneRefusesTheScenarioAtValidation) {
  const std::string text =
      "name: caps\nstages: [dataset, identification]\nidentification:\n  model: core_only\n  nx: 3\n";
  const PluginRegistry& r = RegistryWithCoreOnly();
  try {
    ValidateScenarioForRun(LoadScenarioText(text, "caps.yaml", {}, r), r);
    ADD_FAILURE() << "a core-only class was accepted for training";
  } catch (const InputError& e) {
    EXPECT_TRUE(Contains(e.what(), "identification.model")) << e.what();
    EXPECT_TRUE(Contains(e.what(), "'core_only' does not offer the capability 'sequence_evaluator'")) << e.what();
    EXPECT_TRUE(Contains(e.what(), "which training needs")) << e.what();
  }
}

}  // namespace
}  // namespace issmpc
