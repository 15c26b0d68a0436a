// observer/lstm_observer: the paper's tailored observer (Section "Observer design"),
//   x̂⁺ = σ_g[W_f u + U_f ξ̂ + b_f + L_f(y − ŷ)] ∘ x̂ + σ_g[W_i u + U_i ξ̂ + b_i + L_i(y − ŷ)] ∘ σ_c(W_c u + U_c ξ̂ + b_c)
//   ξ̂⁺ = σ_g[W_o u + U_o ξ̂ + b_o + L_o(y − ŷ)] ∘ σ_c(x̂⁺),   ŷ = C ξ̂ + b_y              eq. (obsv:model)
// with the gains L_f, L_i, L_o ∈ R^{n_x × n_y} tuned by Prop. 3: minimise ‖Â‖₂ (eq. obsv:A_hat) subject
// to Jury's criterion on Â in the corrected form of docs/paper-notes.md#observer-alpha-hat,
//   −1 + σ̂_g^f + α̂ σ̂_g^o + ¼σ̄_c^x‖U_o − L_oC‖ < ¼σ̂_g^f σ̄_c^x‖U_o − L_oC‖ < 1.
// ‖U_• − L_•C‖ are induced 2-norms, the σ̂ arguments ∞-norms of concatenated matrices
// (docs/paper-notes.md#sigma-bar-norms).
//
// Why derivative-free: ‖Â‖ and the constraint are built from ∞-norms and largest singular values,
// nonsmooth exactly where the optimum tends to sit (ties between rows, entries crossing 0). Why these
// defaults (AUGLAG_LN_SBPLX, warm_start = cancellation): they reached the lowest ‖Â‖ on the fixture
// and on random δISS networks. The gains improve the certified rate ρ(Â) < ρ(A_δ) always, but the
// actual decay only where an active output-gate recurrence sets it (they cannot reach the forget-gate
// self-loop nor the U_c path). Measurements and the commands that reproduce them:
// docs/design-notes/lstm_observer.md.
//
// NLopt appears only in this file (docs/architecture.md: third-party headers only in their plugin).
#include <nlopt.h>

#include <Eigen/LU>
#include <Eigen/QR>
#include <Eigen/SVD>
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <memory>
#include <string>
#include <type_traits>
#include <utility>
#include <vector>

#include "issmpc/certificate.h"
#include "issmpc/model_lstm.h"
#include "issmpc/observer.h"
#include "issmpc/options.h"
#include "issmpc/plugin.h"
#include "issmpc/text.h"

namespace {

using issmpc::LstmCertificate;
using issmpc::LstmModel;
using issmpc::Num;
using issmpc::ObserverResult;
using issmpc::ObserverStatus;
using issmpc::OptionSpec;

double Sigmoid(double v) { return 1.0 / (1.0 + std::exp(-v)); }

/// ‖M‖₂ of a 2 × 2 matrix (largest singular value, closed form from ‖M‖_F² and det M).
double Norm2x2(const Eigen::Matrix2d& m) {
  const double f = m.squaredNorm(), d = m.determinant();
  return std::sqrt(0.5 * (f + std::sqrt(std::max(0.0, f * f - 4.0 * d * d))));
}

const char* const kAlgorithms[] = {"LN_COBYLA", "AUGLAG_LN_SBPLX", "AUGLAG_LN_NELDERMEAD"};

std::vector<OptionSpec> Schema() {
  return {
      OptionSpec::String("algorithm", "AUGLAG_LN_SBPLX",
                         "NLopt algorithm for the gain design of Prop. 3 (derivative-free: the objective and "
                         "constraint are nonsmooth). LN_COBYLA handles the two Jury constraints directly; "
                         "AUGLAG_LN_SBPLX / AUGLAG_LN_NELDERMEAD put them in an augmented Lagrangian around a "
                         "simplex method. The default reached the lowest ||A_hat|| on single-output networks "
                         "(measurements in docs/design-notes/lstm_observer.md).",
                         {kAlgorithms[0], kAlgorithms[1], kAlgorithms[2]}),
      OptionSpec::Int("max_evaluations", 4000,
                      "Budget of objective evaluations for the gain design (NLopt maxeval); each costs three "
                      "n_x x n_x singular value decompositions.",
                      1, 1e7),
      OptionSpec::Double(
          "margin", 1e-3,
          "Strict margin on the constraint of docs/paper-notes.md#observer-alpha-hat during the design: both Jury "
          "residuals must stay <= -margin. Capped at min(-r1, -r2)/2 with r1, r2 those of L = 0 "
          "(Prop. 2), so that L = 0 always remains feasible. Dimensionless.",
          0.0, 0.5),
      OptionSpec::Double("initial_step", 0.0,
                         "Initial step of the derivative-free search for every gain entry (normalised units "
                         "of L); 0 = automatic: 0.25 ||U_g||_2 / ||C||_2 for the block of gate g (at least "
                         "1e-4), the size of L_g C that cancels a quarter of U_g.",
                         0.0, 1e3),
      OptionSpec::Double("gain_bound", 10.0,
                         "Box bound |L_ij| <= gain_bound on every gain entry during the design (normalised "
                         "units); large gains saturate the gates' bounds (sigma-hat -> 1) and are never useful.",
                         0.0, 1e6, true),
      OptionSpec::Int("restarts", 0,
                      "Additional runs of the algorithm, each from the best gain found so far with the initial "
                      "step reset: a derivative-free search that collapsed its step at a kink of the nonsmooth "
                      "objective restarts from there. Shares max_evaluations with the first run.",
                      0, 100),
      OptionSpec::String("warm_start", "cancellation",
                         "Starting gain. zero: L = 0 (Prop. 3's always feasible point, A_hat = A_delta). cancellation: "
                         "the best feasible point of L = t [U_f; U_i; U_o] C^+ for t in {0, 0.05, ..., 1} (the "
                         "gain that cancels the part of U_g seen through C; t = 1 is the optimum when C is "
                         "invertible), which includes L = 0. The default: it reaches that optimum when n_y = n_x, "
                         "where the search from zero stalls far from it, and matches zero (to 0.3 % in ||A_hat||) "
                         "otherwise (measurements in docs/design-notes/lstm_observer.md).",
                         {"zero", "cancellation"}),
      OptionSpec::Double("xtol_abs", 1e-9,
                         "Stop when a step changes every gain entry by less than this (NLopt xtol_abs), "
                         "normalised units of L.",
                         0.0, 1.0),
      OptionSpec::Double("ftol_rel", 1e-10,
                         "Stop when a step changes ||A_hat|| by less than this fraction (NLopt ftol_rel).", 0.0, 1.0),
  };
}

nlopt_algorithm MainAlgorithm(const std::string& name) { return name == "LN_COBYLA" ? NLOPT_LN_COBYLA : NLOPT_AUGLAG; }
nlopt_algorithm LocalAlgorithm(const std::string& name) {
  return name == "AUGLAG_LN_NELDERMEAD" ? NLOPT_LN_NELDERMEAD : NLOPT_LN_SBPLX;
}

struct NloptDeleter {
  void operator()(nlopt_opt o) const { nlopt_destroy(o); }
};
using NloptPtr = std::unique_ptr<std::remove_pointer_t<nlopt_opt>, NloptDeleter>;

/// Â(L) and everything it is made of, eqs. (obsv:A_hat)–(obsv:alpha_hat).
struct AHat {
  double sigma_g_f = 0, sigma_g_i = 0, sigma_g_o = 0;  ///< σ̂_g^•, eqs. (obsv:sigma_g_f)–(obsv:sigma_g_o)
  double norm_Mf = 0, norm_Mi = 0, norm_Mo = 0;        ///< ‖U_• − L_• C‖₂
  double alpha = 0;                                    ///< α̂, eq. (obsv:alpha_hat)
  Eigen::Matrix2d A = Eigen::Matrix2d::Zero();
  double jury_r1 = 0;  ///< −1 + σ̂f + α̂σ̂o + ¼σ̄cx‖M_o‖ − ¼σ̂f σ̄cx‖M_o‖ (= tr Â − 1 − det Â), < 0 required
  double jury_r2 = 0;  ///< ¼σ̂f σ̄cx‖M_o‖ − 1 (= det Â − 1), < 0 required
  double norm = 0;     ///< ‖Â‖₂, the objective of Prop. 3
};

/// The design problem of Prop. 3 with preallocated work arrays.
class GainDesign {
 public:
  GainDesign(const LstmModel& m, const LstmCertificate& c, double margin)
      : m_(m), c_(c), margin_(margin), nx_(m.nx()), ny_(m.ny()), M_(nx_, nx_), LC_(nx_, nx_), svd_(nx_, nx_) {}

  int num_variables() const { return 3 * nx_ * ny_; }

  /// p = vec([L_f; L_i; L_o]) (column-major, 3n_x × n_y).
  AHat Evaluate(const double* p) {
    const Eigen::Map<const Eigen::MatrixXd> L(p, 3 * nx_, ny_);
    const issmpc::LstmGate gates[3] = {issmpc::kGateF, issmpc::kGateI, issmpc::kGateO};
    double sigma[3], norm[3];
    for (int k = 0; k < 3; ++k) {
      const issmpc::LstmGate g = gates[k];
      LC_.noalias() = L.middleRows(k * nx_, nx_) * m_.C;
      M_ = m_.Ug(g) - LC_;
      // σ̂_g = σ_g(‖[W_g u_max, U_g − L_g C, b_g, L_g C]‖_∞), u_max = 1 (eq. obsv:sigma_g_f); the row
      // sums are added in the order of issmpc::GateInfNorm so that L = 0 reproduces σ̄_g bit for bit.
      double s = -1.0;
      for (int j = 0; j < nx_; ++j) {
        const double row = m_.Wg(g).row(j).cwiseAbs().sum() * c_.u_max + M_.row(j).cwiseAbs().sum() +
                           std::abs(m_.bg(g)[j]) + LC_.row(j).cwiseAbs().sum();
        s = std::max(s, row);
      }
      sigma[k] = Sigmoid(s);
      svd_.compute(M_);
      norm[k] = svd_.singularValues()[0];
    }
    AHat a;
    a.sigma_g_f = sigma[0];
    a.sigma_g_i = sigma[1];
    a.sigma_g_o = sigma[2];
    a.norm_Mf = norm[0];
    a.norm_Mi = norm[1];
    a.norm_Mo = norm[2];
    const issmpc::LstmBounds& b = c_.bounds;
    // α̂ = ¼‖U_f − L_fC‖ σ̄_g^i σ̄_c^c/(1 − σ̄_g^f) + σ̄_g^i‖U_c‖ + ¼‖U_i − L_iC‖ σ̄_c^c: the plant's own
    // bounds (σ̄, x_bound of the certificate) multiply the observer's mismatch norms, eq. (obsv:alpha_hat).
    a.alpha = 0.25 * a.norm_Mf * c_.x_bound + b.sigma_g_i * b.norm_U_c + 0.25 * a.norm_Mi * b.sigma_c_c;
    const double d_o = 0.25 * c_.sigma_c_x * a.norm_Mo;  // ¼σ̄_c^x‖U_o − L_oC‖
    a.A << a.sigma_g_f, a.alpha, a.sigma_g_f * a.sigma_g_o, d_o + a.sigma_g_o * a.alpha;  // eq. (obsv:A_hat)
    a.jury_r1 =
        -1.0 + a.sigma_g_f + a.alpha * a.sigma_g_o + d_o - a.sigma_g_f * d_o;  // docs/paper-notes.md#observer-alpha-hat
    a.jury_r2 = a.sigma_g_f * d_o - 1.0;
    a.norm = Norm2x2(a.A);
    return a;
  }

  /// The evaluation budget, enforced here (NLopt's AUGLAG may overrun maxeval in its subsidiary
  /// search): once spent, the optimisers in `stop` are told to stop and points count as infeasible.
  void SetBudget(int max_evaluations) { max_evaluations_ = max_evaluations; }
  void SetStop(nlopt_opt main, nlopt_opt local) {
    stop_[0] = main;
    stop_[1] = local;
  }
  bool OverBudget() {
    if (evaluations_ < max_evaluations_) return false;
    for (nlopt_opt o : stop_)
      if (o) nlopt_force_stop(o);
    return true;
  }

  /// Evaluates p and remembers the best point that keeps the margin (whatever the algorithm returns).
  AHat Track(const double* p) {
    ++evaluations_;
    AHat a = Evaluate(p);
    if (a.jury_r1 <= -margin_ && a.jury_r2 <= -margin_ && std::isfinite(a.norm) && a.norm < best_norm_) {
      best_norm_ = a.norm;
      best_.assign(p, p + num_variables());
    }
    last_ = a;
    last_p_.assign(p, p + num_variables());
    return a;
  }
  /// Whether the last evaluation was at `p` (NLopt calls objective and constraints at the same point).
  bool IsLast(const double* p) const {
    return last_p_.size() == static_cast<std::size_t>(num_variables()) && std::equal(last_p_.begin(), last_p_.end(), p);
  }
  /// The evaluation at `p`, reusing the last one.
  const AHat& At(const double* p) {
    if (!IsLast(p)) Track(p);
    return last_;
  }

  // Derivative-free algorithms only: NLopt passes grad = NULL.
  static double Objective(unsigned /*n*/, const double* p, double* /*grad*/, void* self) {
    auto* d = static_cast<GainDesign*>(self);
    if (d->OverBudget()) return HUGE_VAL;
    return d->Track(p).norm;
  }
  static double Constraint1(unsigned /*n*/, const double* p, double* /*grad*/, void* self) {
    auto* d = static_cast<GainDesign*>(self);
    if (d->IsLast(p)) return d->last_.jury_r1 + d->margin_;
    if (d->OverBudget()) return 1.0;
    return d->At(p).jury_r1 + d->margin_;
  }
  static double Constraint2(unsigned /*n*/, const double* p, double* /*grad*/, void* self) {
    auto* d = static_cast<GainDesign*>(self);
    if (d->IsLast(p)) return d->last_.jury_r2 + d->margin_;
    if (d->OverBudget()) return 1.0;
    return d->At(p).jury_r2 + d->margin_;
  }

  int evaluations() const { return evaluations_; }
  double best_norm() const { return best_norm_; }
  const std::vector<double>& best() const { return best_; }

 private:
  const LstmModel& m_;
  const LstmCertificate& c_;
  double margin_;
  int nx_, ny_;
  Eigen::MatrixXd M_, LC_;
  Eigen::JacobiSVD<Eigen::MatrixXd> svd_;
  int evaluations_ = 0;
  int max_evaluations_ = std::numeric_limits<int>::max();
  nlopt_opt stop_[2] = {nullptr, nullptr};
  double best_norm_ = std::numeric_limits<double>::infinity();
  std::vector<double> best_;
  AHat last_;
  std::vector<double> last_p_;
};

class LstmObserver final : public issmpc::Observer {
 public:
  explicit LstmObserver(const issmpc::Options& o)
      : algorithm_(o.GetString("algorithm")),
        max_evaluations_(static_cast<int>(o.GetInt("max_evaluations"))),
        margin_(o.GetDouble("margin")),
        initial_step_(o.GetDouble("initial_step")),
        gain_bound_(o.GetDouble("gain_bound")),
        restarts_(static_cast<int>(o.GetInt("restarts"))),
        warm_start_(o.GetString("warm_start")),
        xtol_abs_(o.GetDouble("xtol_abs")),
        ftol_rel_(o.GetDouble("ftol_rel")) {}

 private:
  /// The gains of Prop. 3 are the LSTM's (eq. obsv:model acts on its f, i, o gates): no other class.
  std::string DoCheckModelClass(const std::string& model_class) const override {
    if (model_class == "lstm") return "";
    return "lstm_observer: the observer of eq. (obsv:model) corrects the f, i, o gates of the paper's LSTM "
           "(gains by Prop. 3) and cannot take a model of class '" +
           (model_class.empty() ? std::string("(unnamed)") : model_class) + "'";
  }

  ObserverResult DoInitialize(const issmpc::RecurrentModel& seam_model, issmpc::ObserverDesign* design) override {
    lstm_ = issmpc::LstmModelOf(seam_model);  // the class is "lstm" (DoCheckModelClass)
    const LstmModel& model = lstm_;
    const int nx = model.nx(), ny = model.ny();
    const LstmCertificate cert = issmpc::Certify(model);
    if (!cert.delta_iss) return NotDeltaIss(cert);

    GainDesign problem(model, cert, 0.0);
    const double margin = std::min(margin_, 0.5 * std::min(-cert.r1, -cert.r2));
    GainDesign design_problem(model, cert, margin);
    design_problem.SetBudget(max_evaluations_);
    const double norm_A_delta = Norm2x2(cert.A_delta);

    const std::vector<double> step = InitialSteps(model, design_problem.num_variables());
    if (warm_start_ == "cancellation") TrackCancellationSegment(model, &design_problem);
    const SearchOutcome search = Search(step, &design_problem);
    const ChosenGains chosen = ChooseGains(design_problem, norm_A_delta, &problem);
    gain_ = Eigen::Map<const Eigen::MatrixXd>(chosen.gains.data(), 3 * nx, ny);
    z_.resize(4 * nx);
    e_.resize(ny);
    Describe(cert, chosen, search, margin, design_problem.evaluations(), norm_A_delta, design);
    return {};
  }

  /// What the gain search did: NLopt's last result and the number of runs.
  struct SearchOutcome {
    nlopt_result result = NLOPT_SUCCESS;
    int runs = 0;
  };
  /// The gains taken and their Â; `fallback` says why L = 0 was taken instead (empty: the tuned gains).
  struct ChosenGains {
    std::vector<double> gains;
    AHat a;
    std::string fallback;
  };

  /// Prop. 2 fails: Thm 3 and Prop. 3 do not apply (kNotApplicable, with the certificate's figures).
  static ObserverResult NotDeltaIss(const LstmCertificate& cert) {
    ObserverResult r;
    r.status = ObserverStatus::kNotApplicable;
    r.message =
        "lstm_observer: the model is not delta-ISS (Prop. 2 needs r1 < 0 and r2 < 0; it has r1 = " + Num(cert.r1) +
        ", r2 = " + Num(cert.r2) + ", rho(A_delta) = " + Num(cert.rho_A_delta) +
        "): Thm 3 (convergence of the observer) assumes rho(A_delta) < 1 and Prop. 3 has no feasible "
        "start L = 0; use a certified model, or the ekf or open_loop observer";
    return r;
  }

  /// The warm start "cancellation": evaluates L = t [U_f; U_i; U_o] C⁺ for t = 0, 0.05, …, 1 (the
  /// design problem keeps the best feasible one); L = 0 (Â = A_δ) is feasible for every δISS model.
  static void TrackCancellationSegment(const LstmModel& model, GainDesign* design_problem) {
    const int nx = model.nx(), ny = model.ny();
    const issmpc::LstmGate gates[3] = {issmpc::kGateF, issmpc::kGateI, issmpc::kGateO};
    const Eigen::MatrixXd C_pinv = model.C.completeOrthogonalDecomposition().pseudoInverse();  // n_x × n_y
    Eigen::MatrixXd base(3 * nx, ny), trial(3 * nx, ny);
    for (int k = 0; k < 3; ++k) base.middleRows(k * nx, nx) = model.Ug(gates[k]) * C_pinv;
    for (int t = 0; t <= 20 && !design_problem->OverBudget(); ++t) {
      trial = (t / 20.0) * base;
      design_problem->Track(trial.data());
    }
  }

  /// The NLopt runs from the best point so far (L = 0 without one), `restarts` more while they gain.
  SearchOutcome Search(const std::vector<double>& step, GainDesign* design_problem) const {
    const std::vector<double> zero(design_problem->num_variables(), 0.0);
    std::vector<double> x = design_problem->best().empty() ? zero : design_problem->best();
    SearchOutcome search;
    for (int run = 0; run <= restarts_; ++run) {
      const int budget = max_evaluations_ - design_problem->evaluations();
      if (budget <= 0) break;
      if (!design_problem->best().empty()) x = design_problem->best();
      const double before = design_problem->best_norm();
      search.result = RunOnce(design_problem, step, budget, &x);
      ++search.runs;
      if (search.result < 0 && search.result != NLOPT_ROUNDOFF_LIMITED) break;
      if (run > 0 && !(design_problem->best_norm() < before)) break;  // a restart that gains nothing ends the search
    }
    return search;
  }

  /// Checks the outcome against the theory, whatever NLopt reported: the best evaluated point that
  /// kept the margin must satisfy docs/paper-notes.md#observer-alpha-hat strictly, have ρ(Â) < 1 (Thm 3)
  /// and improve on L = 0; otherwise L = 0. `problem` evaluates Â without a margin.
  static ChosenGains ChooseGains(const GainDesign& design_problem, double norm_A_delta, GainDesign* problem) {
    ChosenGains c;
    c.gains = design_problem.best();
    if (c.gains.empty()) {
      c.fallback = "no evaluated gain kept the constraint margin";
    } else {
      c.a = problem->Evaluate(c.gains.data());
      const double rho = issmpc::SpectralRadius2(c.a.A);
      if (!(c.a.jury_r1 < 0.0 && c.a.jury_r2 < 0.0)) {
        c.fallback = "the tuned gains violate the constraint of docs/paper-notes.md#observer-alpha-hat (r1_hat = " +
                     Num(c.a.jury_r1) + ", r2_hat = " + Num(c.a.jury_r2) + ")";
      } else if (!(rho < 1.0)) {
        c.fallback = "the tuned gains give rho(A_hat) = " + Num(rho) + " >= 1";
      } else if (!(c.a.norm < norm_A_delta)) {
        c.fallback = "no gain improved on ||A_delta|| = " + Num(norm_A_delta);
      }
    }
    if (!c.fallback.empty()) {
      c.gains.assign(static_cast<std::size_t>(problem->num_variables()), 0.0);
      c.a = problem->Evaluate(c.gains.data());  // Â(0) = A_δ
    }
    return c;
  }

  /// The design's figures and its one-line description.
  void Describe(const LstmCertificate& cert, const ChosenGains& chosen, const SearchOutcome& search, double margin,
                int evaluations, double norm_A_delta, issmpc::ObserverDesign* design) const {
    const AHat& a = chosen.a;
    const double rho_A_hat = issmpc::SpectralRadius2(a.A);
    const char* result_name = nlopt_result_to_string(search.result);
    design->gain = gain_;
    design->values = {{"norm_A_hat", a.norm},
                      {"rho_A_hat", rho_A_hat},
                      {"norm_A_delta", norm_A_delta},
                      {"rho_A_delta", cert.rho_A_delta},
                      {"jury_r1_hat", a.jury_r1},
                      {"jury_r2_hat", a.jury_r2},
                      {"sigma_g_f_hat", a.sigma_g_f},
                      {"sigma_g_i_hat", a.sigma_g_i},
                      {"sigma_g_o_hat", a.sigma_g_o},
                      {"alpha_hat", a.alpha},
                      {"margin", margin},
                      {"nlopt_result", static_cast<double>(search.result)},
                      {"nlopt_evaluations", static_cast<double>(evaluations)},
                      {"nlopt_runs", static_cast<double>(search.runs)},
                      {"fallback", chosen.fallback.empty() ? 0.0 : 1.0}};
    const std::string run = algorithm_ + ", " + std::to_string(search.runs) +
                            (search.runs == 1 ? " run, " : " runs, ") + std::to_string(evaluations) + " evaluations, " +
                            (result_name ? result_name : "?");
    if (chosen.fallback.empty()) {
      design->description = "L tuned by Prop. 3 (" + run + "): ||A_hat|| = " + Num(a.norm) +
                            " (L = 0: " + Num(norm_A_delta) + "), rho(A_hat) = " + Num(rho_A_hat) +
                            " (rho(A_delta) = " + Num(cert.rho_A_delta) + ")";
    } else {
      design->description = "L = 0 (fallback: " + chosen.fallback + "; " + run +
                            "): A_hat = A_delta, ||A_delta|| = " + Num(norm_A_delta) +
                            ", rho(A_delta) = " + Num(cert.rho_A_delta);
    }
  }

  /// Initial step per gate block: the size of an L_g whose L_g C cancels a quarter of U_g.
  std::vector<double> InitialSteps(const LstmModel& model, int n) const {
    const int nx = model.nx(), ny = model.ny();
    std::vector<double> step(n);
    const double norm_C = Eigen::JacobiSVD<Eigen::MatrixXd>(model.C).singularValues()[0];
    const issmpc::LstmGate gates[3] = {issmpc::kGateF, issmpc::kGateI, issmpc::kGateO};
    for (int k = 0; k < 3; ++k) {
      double s = initial_step_;
      if (s <= 0.0) {
        const double norm_U = Eigen::JacobiSVD<Eigen::MatrixXd>(model.Ug(gates[k])).singularValues()[0];
        s = std::max(1e-4, norm_C > 0 ? 0.25 * norm_U / norm_C : 1e-4);
      }
      s = std::min(s, gain_bound_);
      for (int c = 0; c < ny; ++c)
        for (int j = 0; j < nx; ++j) step[c * 3 * nx + k * nx + j] = s;
    }
    return step;
  }

  /// One run of the configured NLopt algorithm from *x with `budget` evaluations; NLopt's result.
  nlopt_result RunOnce(GainDesign* problem, const std::vector<double>& step, int budget, std::vector<double>* x) const {
    const auto n = static_cast<unsigned>(x->size());
    NloptPtr opt(nlopt_create(MainAlgorithm(algorithm_), n));
    if (!opt) return NLOPT_OUT_OF_MEMORY;
    NloptPtr local;
    nlopt_result result = NLOPT_SUCCESS;
    auto check = [&](nlopt_result r) {
      if (result >= 0 && r < 0) result = r;
    };
    check(nlopt_set_min_objective(opt.get(), &GainDesign::Objective, problem));
    check(nlopt_add_inequality_constraint(opt.get(), &GainDesign::Constraint1, problem, 0.0));
    check(nlopt_add_inequality_constraint(opt.get(), &GainDesign::Constraint2, problem, 0.0));
    check(nlopt_set_lower_bounds1(opt.get(), -gain_bound_));
    check(nlopt_set_upper_bounds1(opt.get(), gain_bound_));
    check(nlopt_set_maxeval(opt.get(), budget));
    check(nlopt_set_xtol_abs1(opt.get(), xtol_abs_));
    check(nlopt_set_ftol_rel(opt.get(), ftol_rel_));
    check(nlopt_set_initial_step(opt.get(), step.data()));
    if (MainAlgorithm(algorithm_) == NLOPT_AUGLAG) {
      local.reset(nlopt_create(LocalAlgorithm(algorithm_), n));
      if (!local) return NLOPT_OUT_OF_MEMORY;
      check(nlopt_set_xtol_abs1(local.get(), xtol_abs_));
      check(nlopt_set_ftol_rel(local.get(), ftol_rel_));
      check(nlopt_set_initial_step(local.get(), step.data()));
      check(nlopt_set_local_optimizer(opt.get(), local.get()));
    }
    if (result < 0) return result;
    double f_opt = std::numeric_limits<double>::infinity();
    problem->SetStop(opt.get(), local.get());
    result = nlopt_optimize(opt.get(), x->data(), &f_opt);
    problem->SetStop(nullptr, nullptr);
    return result;
  }

  ObserverResult DoUpdate(const Eigen::VectorXd& u, const Eigen::VectorXd& y_measured, const Eigen::VectorXd& y_hat,
                          Eigen::VectorXd* chi) override {
    const LstmModel& m = lstm_;
    const int n = m.nx();
    auto x = chi->head(n);
    auto xi = chi->tail(n);
    e_ = y_measured - y_hat;  // y − ŷ
    z_.noalias() = m.U * xi;
    z_ += m.b;
    z_.noalias() += m.W * u;
    z_.head(3 * n).noalias() += gain_ * e_;  // + [L_f; L_i; L_o](y − ŷ) on the f, i, o gates
    for (int j = 0; j < n; ++j) {
      const double f = Sigmoid(z_[j]), i = Sigmoid(z_[n + j]), o = Sigmoid(z_[2 * n + j]);
      const double xn = f * x[j] + i * std::tanh(z_[3 * n + j]);  // eq. (obsv:model), x̂⁺
      x[j] = xn;
      xi[j] = o * std::tanh(xn);  // ξ̂⁺ (z_o was formed from the old ξ̂)
    }
    return {};
  }

  std::string algorithm_;
  int max_evaluations_;
  double margin_, initial_step_, gain_bound_;
  int restarts_;
  std::string warm_start_;
  double xtol_abs_, ftol_rel_;
  LstmModel lstm_;         // the model given to Initialize, as the LSTM class
  Eigen::MatrixXd gain_;   // [L_f; L_i; L_o], 3n_x × n_y
  Eigen::VectorXd z_, e_;  // preallocated pre-activations and innovation
};

}  // namespace

ISSMPC_PLUGIN_ENTRY(registrar) {
  issmpc::PluginDescriptor descriptor;
  descriptor.name = "lstm_observer";
  descriptor.description =
      "The paper's LSTM observer (eq. obsv:model), gains tuned by Prop. 3 with NLopt (min ||A_hat|| s.t. "
      "docs/paper-notes.md#observer-alpha-hat)";
  descriptor.options = Schema();
  registrar.Add<issmpc::Observer, LstmObserver>(std::move(descriptor));
}
