// The model conformance checks (docs/writing-a-plugin.md, "Conformance checks: model"): what the seam
// of issmpc/model.h promises and a model class must keep. Every derivative a class provides is
// compared with central differences of the function it differentiates, at random points of its
// invariant set with random inputs in [−1, 1] (Rng: the same points on every machine).
//
// The checks size the network as one layer of 4 states, or, for a class that refuses one layer (a
// stack), two layers of 3; with n_u = n_y = 2 where a check depends on the input and output sizes,
// else n_u = n_y = 1.
#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>
#include <vector>

#include "check_util.h"
#include "checks.h"
#include "issmpc/error.h"
#include "issmpc/model.h"
#include "issmpc/rng.h"
#include "issmpc/text.h"

namespace issmpc::conformance {
namespace {

/// Central-difference step and what the comparisons allow: with h = 1e-6 the truncation error is
/// O(h²·f''') ≈ 1e-12 and the rounding error O(ε_mach·|f|/h) ≈ 1e-10 for |f| ~ 1, so an exact
/// derivative agrees to well within 1e-6 relative; a wrong term (a missing gate, a transposed block)
/// is off by O(1).
constexpr double kStep = 1e-6;
constexpr double kTolerance = 1e-6;
constexpr std::uint64_t kSeed = 20211115;

/// A model of the class, initialised with `seed`, on the first shape it accepts (`io` = 1: n_u = n_y = 1).
std::unique_ptr<RecurrentModel> Initialized(const CheckTarget& t, int io, std::uint64_t seed, CheckContext* ctx) {
  std::string refused;
  for (const std::vector<int>& layers : {std::vector<int>{4}, std::vector<int>{3, 3}}) {
    auto m = t.Make<RecurrentModel>();
    ModelShape shape;
    shape.nu = io;
    shape.ny = io;
    shape.layers = layers;
    try {
      m->Initialize(shape, seed);
      return m;
    } catch (const InputError& e) {
      refused += std::string(refused.empty() ? "" : "; ") + e.what();
    }
  }
  ctx->Expect(false, "Initialize refused both one layer of 4 states and two of 3: " + refused);
  return nullptr;
}

Eigen::VectorXd Params(const RecurrentModel& m) {
  Eigen::VectorXd theta(m.num_params());
  m.GetParams(theta);
  return theta;
}

/// A random state in the model's invariant set (each entry uniform within its bound, at most 1 where
/// the class has no finite bound or no box at all) and a random input in [−1, 1].
void RandomPoint(const RecurrentModel& m, Rng* rng, Eigen::VectorXd* chi, Eigen::VectorXd* u) {
  const Eigen::VectorXd bound =
      m.Has(ModelCapability::kInvariantBox) ? m.StateBound(1.0) : Eigen::VectorXd::Ones(m.state_dim());
  chi->resize(m.state_dim());
  for (int j = 0; j < m.state_dim(); ++j) {
    const double b = std::isfinite(bound[j]) ? bound[j] : 1.0;
    (*chi)[j] = rng->Uniform(-b, b);
  }
  u->resize(m.nu());
  for (int j = 0; j < m.nu(); ++j) (*u)[j] = rng->Uniform(-1.0, 1.0);
}

/// max |a − b| / (1 + max |b|): the comparison of every derivative check.
double RelativeError(const Eigen::MatrixXd& a, const Eigen::MatrixXd& b) {
  return (a - b).cwiseAbs().maxCoeff() / (1.0 + b.cwiseAbs().maxCoeff());
}

/// θ entries the parameter-derivative checks perturb: every one (a network of the checks' size has a
/// few hundred, and each costs two evaluations of a 30-sample run), so no block of θ goes unchecked.
std::vector<int> ParamSample(int num_params) {
  std::vector<int> out(static_cast<std::size_t>(num_params));
  for (int k = 0; k < num_params; ++k) out[static_cast<std::size_t>(k)] = k;
  return out;
}

// ---- the checks ---------------------------------------------------------------------------------

void InitializeIsSeededAndSized(const CheckTarget& t, CheckContext* ctx) {
  auto a = Initialized(t, 1, kSeed, ctx);
  if (!a) return;
  auto b = Initialized(t, 1, kSeed, ctx);
  auto c = Initialized(t, 1, kSeed + 1, ctx);
  if (!ctx->Expect(a->state_dim() >= 1 && a->num_params() >= 1, "state_dim() and num_params() must be >= 1")) return;
  ctx->Expect(a->AllFinite(), "the initial weights are not finite");
  ctx->Expect(BitEqual(Params(*a), Params(*b)), "the same seed gave other initial weights");
  ctx->Expect(!BitEqual(Params(*a), Params(*c)), "seeds " + std::to_string(kSeed) + " and " +
                                                     std::to_string(kSeed + 1) + " gave the same initial weights");
  const auto copy = a->Clone();
  ctx->Expect(copy->shape() == a->shape() && BitEqual(Params(*copy), Params(*a)), "Clone() is not the same model");
  Eigen::VectorXd theta = Params(*a);
  theta *= 0.5;
  a->SetParams(theta);
  ctx->Expect(BitEqual(Params(*a), theta), "GetParams after SetParams(θ) is not θ");
  ctx->Note("state_dim " + std::to_string(a->state_dim()) + ", " + std::to_string(a->num_params()) + " parameters");
}

void WeightsJsonRoundTrip(const CheckTarget& t, CheckContext* ctx) {
  auto a = Initialized(t, 2, kSeed, ctx);
  if (!a) return;
  auto b = t.Make<RecurrentModel>();
  b->LoadWeights(a->shape(), a->WeightsJson(), "round trip");
  ctx->Expect(b->shape() == a->shape(), "LoadWeights(WeightsJson()) changed the shape");
  ctx->Expect(BitEqual(Params(*a), Params(*b)),
              "LoadWeights(WeightsJson()) changed θ (the text must round-trip exactly)");
  for (const char* bad : {"{", "[]", "{}"}) {
    auto c = t.Make<RecurrentModel>();
    try {
      c->LoadWeights(a->shape(), bad, "bad weights");
      ctx->Expect(false, std::string("LoadWeights of '") + bad + "' did not throw InputError");
    } catch (const InputError& e) {
      ctx->Expect(std::string(e.what()).find("bad weights") != std::string::npos,
                  std::string("the InputError for '") + bad + "' does not name the source: " + e.what());
    }
  }
}

void StepJacobiansMatchFiniteDifferences(const CheckTarget& t, CheckContext* ctx) {
  auto m = Initialized(t, 2, kSeed, ctx);
  if (!m) return;
  const int d = m->state_dim(), nu = m->nu();
  Rng rng(kSeed, 1);
  double worst = 0;
  for (int trial = 0; trial < 5; ++trial) {
    Eigen::VectorXd chi, u, next(d), next2(d), plus(d), minus(d);
    RandomPoint(*m, &rng, &chi, &u);
    Eigen::MatrixXd A(d, d), B(d, nu), A_fd(d, d), B_fd(d, nu);
    m->StepJacobians(chi, u, next, A, B);
    m->Step(chi, u, next2);
    ctx->Expect((next - next2).cwiseAbs().maxCoeff() <= 1e-14 * (1 + next2.cwiseAbs().maxCoeff()),
                "StepJacobians' χ⁺ differs from Step's");
    // χ⁺ may alias χ (model.h): the same bits in place, for Step and StepJacobians.
    Eigen::VectorXd in_place = chi;
    m->Step(in_place, u, in_place);
    ctx->Expect(BitEqual(in_place, next2), "Step(χ, u, χ) in place differs from Step into another vector");
    in_place = chi;
    Eigen::MatrixXd A2(d, d), B2(d, nu);
    m->StepJacobians(in_place, u, in_place, A2, B2);
    ctx->Expect(BitEqual(in_place, next) && BitEqual(A2, A) && BitEqual(B2, B),
                "StepJacobians(χ, u, χ, …) in place differs from StepJacobians into another vector");
    for (int j = 0; j < d + nu; ++j) {
      Eigen::VectorXd cp = chi, cm = chi, up = u, um = u;
      if (j < d) {
        cp[j] += kStep;
        cm[j] -= kStep;
      } else {
        up[j - d] += kStep;
        um[j - d] -= kStep;
      }
      m->Step(cp, up, plus);
      m->Step(cm, um, minus);
      (j < d ? A_fd.col(j) : B_fd.col(j - d)) = (plus - minus) / (2 * kStep);
    }
    worst = std::max({worst, RelativeError(A, A_fd), RelativeError(B, B_fd)});
  }
  ctx->Expect(worst <= kTolerance, "∂χ⁺/∂χ or ∂χ⁺/∂u differs from central differences by " + Num(worst, 3) +
                                       " (relative) > " + Num(kTolerance, 3));
  ctx->Note("largest relative error " + Num(worst, 2));
}

void OutputMapIsOutput(const CheckTarget& t, CheckContext* ctx) {
  auto m = Initialized(t, 2, kSeed, ctx);
  if (!m) return;
  Eigen::MatrixXd C;
  Eigen::VectorXd b;
  m->OutputMap(&C, &b);
  if (!ctx->Expect(C.rows() == m->ny() && C.cols() == m->state_dim() && b.size() == m->ny(),
                   "OutputMap is not n_y × state_dim and n_y")) {
    return;
  }
  Rng rng(kSeed, 2);
  Eigen::VectorXd chi, u, y(m->ny());
  RandomPoint(*m, &rng, &chi, &u);
  m->Output(chi, y);
  const Eigen::VectorXd expected = C * chi + b;
  ctx->Expect((y - expected).cwiseAbs().maxCoeff() <= 1e-12 * (1 + expected.cwiseAbs().maxCoeff()),
              "Output(χ) is not C_χ χ + b_y of OutputMap");
}

/// The free-run experiment the sequence checks evaluate: 30 samples, washout 5, from χ0 = 0.
struct Experiment {
  Eigen::MatrixXd u, y;
  int washout = 5;
  Eigen::VectorXd chi0;
};
Experiment MakeExperiment(const RecurrentModel& m) {
  Experiment e;
  e.u = StepSequence(Eigen::VectorXd::Constant(m.nu(), -1.0), Eigen::VectorXd::Constant(m.nu(), 1.0), 30, kSeed, 3);
  e.y = StepSequence(Eigen::VectorXd::Constant(m.ny(), -0.5), Eigen::VectorXd::Constant(m.ny(), 0.5), 30, kSeed, 4);
  e.chi0 = Eigen::VectorXd::Zero(m.state_dim());
  return e;
}

/// Skips the check (true) when the class does not claim `c`.
bool SkipUnless(const RecurrentModel& m, ModelCapability c, CheckContext* ctx) {
  if (m.Has(c)) return false;
  ctx->Skip(std::string("the class does not claim the capability '") + ToString(c) + "'");
  return true;
}

void SequenceGradientMatchesFiniteDifferences(const CheckTarget& t, CheckContext* ctx) {
  auto m = Initialized(t, 2, kSeed, ctx);
  if (!m || SkipUnless(*m, ModelCapability::kSequenceEvaluator, ctx)) return;
  const Experiment e = MakeExperiment(*m);
  auto eval = m->MakeSequenceEvaluator();
  const int P = m->num_params(), R = (30 - e.washout) * m->ny();
  Eigen::VectorXd grad = Eigen::VectorXd::Zero(P), res(R);
  const double mse = eval->Mse(e.u, e.y, e.washout, e.chi0, &grad);
  Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor> J(R, P);
  eval->Residuals(e.u, e.y, e.washout, e.chi0, res.data(), J.data());
  ctx->Expect(std::abs(res.squaredNorm() / R - mse) <= 1e-12 * (1 + mse),
              "Mse is not the mean of the squared Residuals");
  const Eigen::VectorXd theta = Params(*m);
  double worst_g = 0, worst_j = 0;
  Eigen::VectorXd rp(R), rm(R);
  for (int k : ParamSample(P)) {
    Eigen::VectorXd tp = theta, tm = theta;
    tp[k] += kStep;
    tm[k] -= kStep;
    m->SetParams(tp);
    const double fp = eval->Mse(e.u, e.y, e.washout, e.chi0, nullptr);
    eval->Residuals(e.u, e.y, e.washout, e.chi0, rp.data(), nullptr);
    m->SetParams(tm);
    const double fm = eval->Mse(e.u, e.y, e.washout, e.chi0, nullptr);
    eval->Residuals(e.u, e.y, e.washout, e.chi0, rm.data(), nullptr);
    m->SetParams(theta);
    worst_g = std::max(worst_g, std::abs(grad[k] - (fp - fm) / (2 * kStep)) / (1 + grad.cwiseAbs().maxCoeff()));
    worst_j = std::max(worst_j, RelativeError(J.col(k), (rp - rm) / (2 * kStep)));
  }
  ctx->Expect(worst_g <= kTolerance, "∂MSE/∂θ differs from central differences by " + Num(worst_g, 3) + " (relative)");
  ctx->Expect(worst_j <= kTolerance, "the residual Jacobian differs from central differences by " + Num(worst_j, 3));
  ctx->Note("largest relative errors: gradient " + Num(worst_g, 2) + ", Jacobian " + Num(worst_j, 2));
}

void StabilityResidualGradientsMatchFiniteDifferences(const CheckTarget& t, CheckContext* ctx) {
  auto m = Initialized(t, 1, kSeed, ctx);
  if (!m || SkipUnless(*m, ModelCapability::kTrainingPenalty, ctx)) return;
  const ModelCertificate cert = m->Certify(1.0);
  Eigen::VectorXd exact, smooth, plus, minus;
  Eigen::MatrixXd G;
  m->StabilityResiduals(1.0, 0.0, &exact, nullptr);
  if (!ctx->Expect(
          cert.residuals.size() >= 1 && cert.residual_names.size() == static_cast<std::size_t>(cert.residuals.size()),
          "the certificate names as many residuals as it has, at least one")) {
    return;
  }
  ctx->Expect(exact.size() == cert.residuals.size() && BitEqual(exact, cert.residuals),
              "StabilityResiduals(smoothing 0) are not Certify()'s residuals");
  const double smoothing = 0.05;  // smooth enough for central differences at h = 1e-6
  m->StabilityResiduals(1.0, smoothing, &smooth, &G);
  ctx->Expect((smooth.array() >= exact.array() - 1e-12).all(),
              "the smoothed residuals are not upper bounds of the exact ones");
  if (!ctx->Expect(G.rows() == m->num_params() && G.cols() == smooth.size(),
                   "the gradients are not num_params × #residuals"))
    return;
  const Eigen::VectorXd theta = Params(*m);
  double worst = 0;
  for (int k : ParamSample(m->num_params())) {
    Eigen::VectorXd tp = theta, tm = theta;
    tp[k] += kStep;
    tm[k] -= kStep;
    m->SetParams(tp);
    m->StabilityResiduals(1.0, smoothing, &plus, nullptr);
    m->SetParams(tm);
    m->StabilityResiduals(1.0, smoothing, &minus, nullptr);
    m->SetParams(theta);
    worst = std::max(worst, RelativeError(G.row(k).transpose(), (plus - minus) / (2 * kStep)));
  }
  ctx->Expect(worst <= kTolerance,
              "the smoothed residuals' gradients differ from central differences by " + Num(worst, 3));
  ctx->Note(std::string(cert.delta_iss ? "δISS" : "not δISS") + ", largest relative error " + Num(worst, 2));
}

void StateBoundIsInvariant(const CheckTarget& t, CheckContext* ctx) {
  auto m = Initialized(t, 2, kSeed, ctx);
  if (!m || SkipUnless(*m, ModelCapability::kInvariantBox, ctx)) return;
  const Eigen::VectorXd bound = m->StateBound(1.0);
  if (!ctx->Expect(bound.size() == m->state_dim() && (bound.array() > 0).all(),
                   "StateBound is not state_dim positive entries"))
    return;
  if (!bound.allFinite()) {
    ctx->Skip("the class gives no finite box for some state entries");
    return;
  }
  Rng rng(kSeed, 5);
  Eigen::VectorXd chi, u, next(m->state_dim());
  for (int trial = 0; trial < 200; ++trial) {
    RandomPoint(*m, &rng, &chi, &u);
    m->Step(chi, u, next);
    const double excess = (next.cwiseAbs() - bound).maxCoeff();
    if (!ctx->Expect(excess <= 1e-12 * (1 + bound.maxCoeff()),
                     "a step from inside the box left it by " + Num(excess, 3)))
      return;
  }
}

/// Calls the entry of capability `c` on `m` (small valid arguments).
void CallEntry(const RecurrentModel& m, ModelCapability c) {
  Eigen::VectorXd v(m.state_dim()), r;
  Rng rng(kSeed, 9);
  switch (c) {
    case ModelCapability::kCertificate:
      m.Certify(1.0);
      return;
    case ModelCapability::kTrainingPenalty:
      m.StabilityResiduals(1.0, 0.0, &r, nullptr);
      return;
    case ModelCapability::kSequenceEvaluator:
      m.MakeSequenceEvaluator();
      return;
    case ModelCapability::kInvariantBox:
      m.SampleInitialState(1.0, &rng, v);
      return;
    case ModelCapability::kStacking:
      m.Stacking();
      return;
    case ModelCapability::kHorizonKernel:
    case ModelCapability::kTerminalWeight:
      return;  // these have defaults every class gets (the generic kernel, the default ingredient)
  }
}

/// What the class claims is consistent, and every entry of what it does not claim refuses with a
/// std::logic_error naming the class and the capability.
void CapabilitiesAreKept(const CheckTarget& t, CheckContext* ctx) {
  auto m = Initialized(t, 1, kSeed, ctx);
  if (!m) return;
  const ModelCapabilities caps = m->capabilities();
  ctx->Expect(!caps.Has(ModelCapability::kTrainingPenalty) || caps.Has(ModelCapability::kCertificate),
              "it claims the training penalty without the certificate whose residuals it penalises");
  std::string claimed;
  for (ModelCapability c : ModelCapabilities::All()) {
    if (caps.Has(c)) {
      claimed += (claimed.empty() ? "" : ", ") + std::string(ToString(c));
      continue;
    }
    if (c == ModelCapability::kHorizonKernel || c == ModelCapability::kTerminalWeight) continue;
    try {
      CallEntry(*m, c);
      ctx->Expect(false, std::string("the entry of '") + ToString(c) + "', which it does not claim, did not refuse");
    } catch (const std::logic_error& e) {
      const std::string what = e.what();
      ctx->Expect(
          what.find(ToString(c)) != std::string::npos && what.find(m->class_name()) != std::string::npos,
          std::string("the refusal of '") + ToString(c) + "' does not name the capability and the class: " + what);
    }
  }
  if (caps.Has(ModelCapability::kStacking)) {
    ctx->Expect(m->Stacking().feed_size >= 1, "it claims stacking, but its Stacking() feeds no state");
  }
  if (caps.Has(ModelCapability::kHorizonKernel)) {  // its own kernel steps as Step does
    Rng rng(kSeed, 10);
    Eigen::VectorXd chi, u, next(m->state_dim()), kernel_next(m->state_dim());
    RandomPoint(*m, &rng, &chi, &u);
    m->Step(chi, u, next);
    m->MakeHorizonKernel(1)->Forward(0, chi.data(), u.data(), kernel_next.data());
    ctx->Expect((kernel_next - next).cwiseAbs().maxCoeff() <= 1e-12 * (1 + next.cwiseAbs().maxCoeff()),
                "it claims a horizon kernel whose Forward is not Step");
  }
  if (caps.Has(ModelCapability::kTerminalWeight)) {  // its own weight, or an InputError (not δISS)
    try {
      const TerminalWeight w = m->ControlTerminalWeight(Eigen::MatrixXd::Identity(m->state_dim(), m->state_dim()), 1.0);
      ctx->Expect(w.P_chi.rows() == m->state_dim(), "it claims a terminal weight but returned none");
    } catch (const InputError&) {
      // a model of the class that is not δISS has no terminal weight: the refusal is the answer
    }
  }
  ctx->Note("claims: " + (claimed.empty() ? std::string("the core only") : claimed));
}

}  // namespace

std::vector<ConformanceCheck> ModelChecks() {
  return {
      {"initialize_is_seeded_and_sized",
       "Initialize gives finite weights, the same for a seed and others for another; Clone and SetParams/GetParams are "
       "exact",
       InitializeIsSeededAndSized},
      {"weights_json_round_trip",
       "LoadWeights(WeightsJson()) gives the same θ bit for bit; malformed weights are an InputError naming the source",
       WeightsJsonRoundTrip},
      {"step_jacobians_match_finite_differences",
       "∂χ⁺/∂χ and ∂χ⁺/∂u agree with central differences of Step (relative 1e-6) at 5 random points; χ⁺ may alias χ",
       StepJacobiansMatchFiniteDifferences},
      {"output_map_is_output", "Output(χ) = C_χ χ + b_y of OutputMap", OutputMapIsOutput},
      {"sequence_gradient_matches_finite_differences",
       "the free-run MSE's gradient and the residual Jacobian agree with central differences in every entry of θ; MSE "
       "= mean squared residual",
       SequenceGradientMatchesFiniteDifferences},
      {"stability_residual_gradients_match_finite_differences",
       "the smoothed certificate residuals bound the exact ones and their gradients agree with central differences",
       StabilityResidualGradientsMatchFiniteDifferences},
      {"state_bound_is_invariant",
       "200 steps from random states in StateBound's box, inputs in [-1, 1], stay in the box", StateBoundIsInvariant},
      {"capabilities_are_kept",
       "what the class claims (DoCapabilities) is consistent; every entry of a capability it does not claim refuses, "
       "naming the class and the capability",
       CapabilitiesAreKept},
  };
}

}  // namespace issmpc::conformance
