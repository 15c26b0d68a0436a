#pragma once
// The `model` plugin category: a recurrent model class (the paper's LSTM, the GRU of docs/models.md,
// stacks of them, or a class of the user's own) seen by the framework only through RecurrentModel:
// a small core every class gives and capabilities a class may offer (ModelCapability).
//
//   χ(k+1) = f(χ(k), u(k); θ),   y(k) = g(χ(k); θ)
//
// in normalised units (u, y ∈ [−1, 1]). The core, which every class gives: its sizes and parameter
// vector θ; an allocation-free step and output (an affine output map); the step Jacobians
// (observers, MPC); its weights as the model file's JSON. What a class may offer besides, and says so
// in DoCapabilities: the stability certificate read off the weights, its residuals' gradients in θ
// (the training penalty), the free-run loss with its derivatives (trainers), a box holding its
// invariant set (random initial states), the stacking hooks, a horizon kernel and a terminal weight
// of its own. A stage that needs a capability the class lacks refuses at validation (Lacks).
//
// As for every category, the public functions are non-virtual: they check sizes (a wrong size is
// std::invalid_argument, API misuse) and call the private Do… of the class.
#include <cstdint>
#include <initializer_list>
#include <memory>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "issmpc/plugin.h"
#include "issmpc/rng.h"

namespace issmpc {

/// The sizes of a network: n_u and n_y come from the data, the state size of each layer from the
/// user (one entry: a single-layer network).
struct ModelShape {
  int nu = 1;
  int ny = 1;
  std::vector<int> layers = {7};
  /// Empty when valid (1 ≤ n_u, n_y ≤ 100; 1 to 8 layers of 1 to 1000 states), else what is wrong.
  std::string Validate() const;
  bool operator==(const ModelShape& o) const { return nu == o.nu && ny == o.ny && layers == o.layers; }
};

/// A model's stability certificate in a class-independent form. The class's own figures (bounds,
/// norms, matrices) are in `json`, what `issmpc certify --json` prints.
struct ModelCertificate {
  double u_max = 1.0;
  bool iss = false;        ///< the class's ISS condition holds (every layer's, for a stack)
  bool delta_iss = false;  ///< the class's δISS condition holds (every layer's, for a stack)
  /// The residuals whose negativity is the δISS condition, by name (the LSTM: r1, r2 of Prop. 2; the
  /// GRU: nu_delta_iss; a stack: "layer<ℓ>.<name>"): what the training penalty pushes below −ε.
  std::vector<std::string> residual_names;
  Eigen::VectorXd residuals;
  std::string json;    ///< every figure of the certificate, as a JSON object (text)
  std::string report;  ///< the class's own report for `issmpc certify` (lines of text); "": the residuals only
};

/// How a class names itself and its state in messages and logs (RecurrentModel::Description). Empty
/// fields are filled with the defaults below.
struct ModelDescription {
  std::string label;  ///< e.g. "LSTM"; default "<class> model" ("model" for a class without a name)
  std::string
      state;  ///< what χ is, e.g. "χ = [x; ξ], 2 n_x with n_x = 7"; default "the model's state χ, state_dim = d"
  /// Why the control stage needs the δISS certificate; default: the terminal ingredient and the
  /// steady states (docs/models.md#terminal-ingredient).
  std::string certificate_use;
  /// A name per entry of χ (e.g. x1…x7, xi1…xi7 of the LSTM), for plants and figures made of the
  /// model; default chi1…chi<state_dim>. A class that gives them gives state_dim of them.
  std::vector<std::string> state_names;
};

/// Loss and derivatives of free runs of one model, with work arrays of its own (one per thread).
/// Made by RecurrentModel::MakeSequenceEvaluator; it evaluates the model's *current* weights, so it
/// must not outlive its model, and it is valid while the model keeps the shape it had then (a new
/// Initialize or LoadWeights of another shape needs a new evaluator). The public functions check
/// their arguments against that shape (std::invalid_argument) and call the class's Do….
class ModelSequenceEvaluator {
 public:
  virtual ~ModelSequenceEvaluator() = default;
  /// MSE = (1 / (n_y · (T − washout))) Σ_{k ≥ washout} ‖y(k) − y_target(k)‖² of the free run from χ0
  /// over u (T × n_u); if `gradient` is given (size num_params), adds ∂MSE/∂θ to it.
  double Mse(const Eigen::MatrixXd& u, const Eigen::MatrixXd& y_target, int washout, const Eigen::VectorXd& chi0,
             Eigen::VectorXd* gradient);
  /// Residuals y(k) − y_target(k) for k ≥ washout (n_y per sample) and, if `jacobian_row_major` is
  /// not null, their Jacobian in θ ((T − washout)·n_y × num_params, row-major); preallocated storage.
  void Residuals(const Eigen::MatrixXd& u, const Eigen::MatrixXd& y_target, int washout, const Eigen::VectorXd& chi0,
                 double* residuals, double* jacobian_row_major);

 private:
  friend class RecurrentModel;  // records the shape the arguments are checked against
  void Check(const char* function, const Eigen::MatrixXd& u, const Eigen::MatrixXd& y_target, int washout,
             const Eigen::VectorXd& chi0) const;
  virtual double DoMse(const Eigen::MatrixXd& u, const Eigen::MatrixXd& y_target, int washout,
                       const Eigen::VectorXd& chi0, Eigen::VectorXd* gradient) = 0;
  virtual void DoResiduals(const Eigen::MatrixXd& u, const Eigen::MatrixXd& y_target, int washout,
                           const Eigen::VectorXd& chi0, double* residuals, double* jacobian_row_major) = 0;
  int nu_ = 0, ny_ = 0, state_dim_ = 0, num_params_ = 0;
};

/// What a model class may offer beyond the core, in the way a solver says which program attributes
/// it takes. A stage that needs one the class lacks refuses at validation with
/// RecurrentModel::Lacks's message; calling the capability's entry anyway is a programming error
/// (std::logic_error naming the class and the capability). The conformance suite checks each claim.
enum class ModelCapability : unsigned {
  kCertificate = 1U << 0,        ///< Certify: the ISS/δISS verdict and named residuals read off the weights
  kTrainingPenalty = 1U << 1,    ///< StabilityResiduals and their gradients in θ (needs kCertificate)
  kSequenceEvaluator = 1U << 2,  ///< MakeSequenceEvaluator: the free-run loss and its derivatives in θ
  kInvariantBox = 1U << 3,       ///< StateBound, SampleInitialState: a box holding the invariant set
  kStacking = 1U << 4,           ///< Stacking, StepVjp: a layer of a deep network
  kHorizonKernel = 1U << 5,      ///< a horizon kernel of its own (else the generic one on StepJacobians)
  kTerminalWeight = 1U << 6,     ///< a terminal weight of its own (else the MPC's default ingredient)
};
/// "certificate", "training_penalty", "sequence_evaluator", "invariant_box", "stacking",
/// "horizon_kernel", "terminal_weight".
const char* ToString(ModelCapability capability);
/// What the capability gives, in a few words (messages).
const char* Describe(ModelCapability capability);

/// A set of capabilities.
class ModelCapabilities {
 public:
  ModelCapabilities() = default;
  ModelCapabilities(std::initializer_list<ModelCapability> capabilities);
  bool Has(ModelCapability c) const { return (bits_ & static_cast<unsigned>(c)) != 0; }
  ModelCapabilities& Add(ModelCapability c);
  /// The capabilities in the set, in the enum's order.
  std::vector<ModelCapability> List() const;
  /// Every capability, in the enum's order.
  static std::vector<ModelCapability> All();
  bool operator==(const ModelCapabilities& o) const { return bits_ == o.bits_; }

 private:
  unsigned bits_ = 0;
};

class ModelHorizonKernel;  // ---- Control: defined at the end of this file
struct TerminalWeight;     // ---- Control

class RecurrentModel : public PluginObject {
 public:
  static constexpr PluginCategory kCategory = PluginCategory::kModel;

  // ---- Architecture and weights ----------------------------------------------------------------
  /// Sizes the network as `shape` and draws its weights at random (seeded: the same seed gives the
  /// same weights). Throws InputError when the class cannot take the shape (e.g. more layers than it
  /// has), with what it allows.
  void Initialize(const ModelShape& shape, std::uint64_t seed);
  /// Reads the weights from a model file's "weights" object (JSON text) for `shape`; InputError names
  /// `source` and the field that is missing, of the wrong size or not finite.
  void LoadWeights(const ModelShape& shape, const std::string& weights_json, const std::string& source);
  /// The "weights" object of the model file (JSON text); LoadWeights of it gives the same model.
  std::string WeightsJson() const;
  const ModelShape& shape() const { return shape_; }
  int nu() const { return shape_.nu; }
  int ny() const { return shape_.ny; }
  int state_dim() const { return state_dim_; }
  int num_params() const { return num_params_; }
  /// θ in the class's documented order.
  void GetParams(Eigen::Ref<Eigen::VectorXd> theta) const;
  void SetParams(const Eigen::Ref<const Eigen::VectorXd>& theta);
  bool AllFinite() const;
  /// A copy with the same class, options and weights.
  std::unique_ptr<RecurrentModel> Clone() const;

  // ---- Dynamics (normalised units; allocation-free) --------------------------------------------
  /// χ⁺ = f(χ, u). chi_next may alias chi (a class reads χ before it writes χ⁺).
  void Step(const Eigen::Ref<const Eigen::VectorXd>& chi, const Eigen::Ref<const Eigen::VectorXd>& u,
            Eigen::Ref<Eigen::VectorXd> chi_next) const;
  /// χ⁺ and the Jacobians ∂χ⁺/∂χ (state_dim × state_dim) and ∂χ⁺/∂u (state_dim × n_u).
  void StepJacobians(const Eigen::Ref<const Eigen::VectorXd>& chi, const Eigen::Ref<const Eigen::VectorXd>& u,
                     Eigen::Ref<Eigen::VectorXd> chi_next, Eigen::Ref<Eigen::MatrixXd> d_chi,
                     Eigen::Ref<Eigen::MatrixXd> d_u) const;
  /// y = g(χ).
  void Output(const Eigen::Ref<const Eigen::VectorXd>& chi, Eigen::Ref<Eigen::VectorXd> y) const;
  /// The output map of every model class is affine, y = C_χ χ + b_y (the conformance check
  /// output_map_is_output holds a class to it); this is C_χ (n_y × state_dim) and b_y.
  void OutputMap(Eigen::MatrixXd* c_chi, Eigen::VectorXd* b_y) const;
  /// Free run from χ0 over u (T × n_u): y (T × n_y), y(k) = g(χ(k)).
  Eigen::MatrixXd Simulate(const Eigen::MatrixXd& u, const Eigen::VectorXd& chi0) const;

  // ---- Capabilities -----------------------------------------------------------------------------
  /// What the class offers beyond the core (DoCapabilities).
  ModelCapabilities capabilities() const;
  bool Has(ModelCapability c) const { return capabilities().Has(c); }
  /// "" when the class offers `c`; else why `needed_for` cannot run: "the model class '<name>' does
  /// not offer the capability '<c>' (<what it gives>), which <needed_for> needs; it offers: <list>".
  std::string Lacks(ModelCapability c, const std::string& needed_for) const;

  // ---- Training (capability kSequenceEvaluator) -------------------------------------------------
  std::unique_ptr<ModelSequenceEvaluator> MakeSequenceEvaluator() const;

  // ---- Stability (capabilities kCertificate, kTrainingPenalty, kInvariantBox) ------------------
  /// The certificate for inputs bounded by u_max (1 after normalisation).
  ModelCertificate Certify(double u_max = 1.0) const;
  /// The certificate's residuals (Certify().residuals, same order) and, if `gradients` is given,
  /// their gradients in θ as columns (num_params × #residuals). smoothing = 0: the exact residuals and
  /// (sub)gradients; > 0: smooth upper bounds of them (their negativity still certifies), for
  /// gradient-based training. Throws std::invalid_argument for a negative or non-finite smoothing.
  void StabilityResiduals(double u_max, double smoothing, Eigen::VectorXd* residuals, Eigen::MatrixXd* gradients) const;
  /// A box |χ_j| ≤ bound_j holding the model's invariant set for inputs bounded by u_max (random
  /// initial states are drawn from it); +inf where the class has none.
  Eigen::VectorXd StateBound(double u_max = 1.0) const;
  /// A random state of that set, drawn from `rng` (the mismatch stage's scenarios start there): by
  /// default uniform in the box of StateBound, entry by entry; a class may draw otherwise (the LSTM
  /// keeps the paper's draw). Throws InputError when the class has no bounded box to draw from.
  void SampleInitialState(double u_max, Rng* rng, Eigen::Ref<Eigen::VectorXd> chi) const;

  // ---- Training init ----------------------------------------------------------------------------
  /// The first weights of a training run (TrainingProblem::InitialModel): sized as `shape`, drawn at
  /// random (seeded), and shrunk until the certificate holds with clearance (every residual of
  /// Certify(u_max) below −clearance), so that training starts inside the certified region. A class
  /// chooses its draw and what it shrinks (DoInitializeForTraining); the default is Initialize(shape,
  /// seed) and then θ ← 0.85 θ (all of it), at most 60 times, until the residuals are below −clearance.
  /// Throws InputError like Initialize; std::invalid_argument for u_max ≤ 0 or clearance < 0.
  void InitializeForTraining(const ModelShape& shape, std::uint64_t seed, double u_max, double clearance);

  // ---- Stacking (capability kStacking): a layer of a deep network (docs/models.md#deep-networks) --
  /// What a stack needs of a layer of this class (a class that claims kStacking gives feed_size ≥ 1;
  /// one that does not cannot be a layer). A stack makes each layer by Clone() of an unsized model
  /// of the class, sizes it as one layer with n_u = the fed size of the layer below and n_y = 1, and
  /// uses θ's leading num_step_params entries only (the layer's output map is not used).
  struct StackingInfo {
    int feed_offset = 0;      ///< the layer above is fed χ⁺[feed_offset, feed_offset + feed_size) …
    int feed_size = 0;        ///< … each entry in [−1, 1] on the invariant set (so its u_max is 1)
    int num_step_params = 0;  ///< f depends on θ[0, num_step_params) only; the rest is the output map
  };
  /// The class's stacking figures, checked against state_dim and num_params (std::logic_error, as
  /// when the class lacks kStacking).
  StackingInfo Stacking() const;
  /// The vector–Jacobian products of one step at (χ, u), for back-propagation through a stack: given
  /// λ = ∂L/∂χ⁺ (state_dim), adds (∂χ⁺/∂θ)ᵀ λ to grad_theta (num_step_params entries, θ's step part)
  /// and writes (∂χ⁺/∂χ)ᵀ λ to lambda_chi (state_dim) and (∂χ⁺/∂u)ᵀ λ to lambda_u (n_u). Rows of
  /// ∂χ⁺/∂θ are these products with unit vectors (the stack's forward sensitivities). Allocation-free;
  /// the outputs must not alias λ. Without the stacking hooks: std::logic_error.
  void StepVjp(const Eigen::Ref<const Eigen::VectorXd>& chi, const Eigen::Ref<const Eigen::VectorXd>& u,
               const Eigen::Ref<const Eigen::VectorXd>& lambda, Eigen::Ref<Eigen::VectorXd> grad_theta,
               Eigen::Ref<Eigen::VectorXd> lambda_chi, Eigen::Ref<Eigen::VectorXd> lambda_u) const;
  // ---- Control (MPC and observers, docs/models.md#control) --------------------------------------
  /// The model plugin's name, the model file's "class" (e.g. "gru"); "" when the class does not say
  /// (observers that take one class only ask for it).
  std::string class_name() const;
  /// The class's words for itself and its state (messages, logs), defaults filled in.
  ModelDescription Description() const;
  /// Runs the model over an MPC horizon of up to `max_stages` steps with work arrays of its own (one
  /// per MpcProblem; it evaluates the model's current weights and must not outlive it). The default
  /// kernel works on Step and StepJacobians and has no second-order part (the MPC is Gauss–Newton
  /// only); a class may supply a faster one with exact second directional derivatives. Throws
  /// std::invalid_argument when max_stages < 1.
  std::unique_ptr<ModelHorizonKernel> MakeHorizonKernel(int max_stages) const;
  /// The class's own terminal weight of the MPC cost ‖χ(k+N) − χ̄‖²_P for the state weight Q
  /// (state_dim × state_dim) with q = λ_max(Q), independent of the target (the LSTM: the paper's P of
  /// eq. mpc:P_matrix from A_δ). An empty P_chi: the class supplies none and the MPC uses its default
  /// (docs/models.md#terminal-ingredient). May throw InputError (e.g. the model is not δISS).
  TerminalWeight ControlTerminalWeight(const Eigen::MatrixXd& Q, double q) const;

 protected:
  /// For a class's DoInitialize/DoLoadWeights: records the shape and the sizes the checks use.
  void SetSizes(const ModelShape& shape, int state_dim, int num_params);

 private:
  /// Throws std::logic_error naming the class, the capability and `entry` when the class lacks `c`.
  void Require(ModelCapability c, const char* entry) const;
  ModelShape shape_{0, 0, {}};
  int state_dim_ = 0;
  int num_params_ = 0;

  // ---- The core: every class gives these -------------------------------------------------------
  virtual void DoInitialize(const ModelShape& shape, std::uint64_t seed) = 0;
  virtual void DoLoadWeights(const ModelShape& shape, const std::string& weights_json, const std::string& source) = 0;
  virtual std::string DoWeightsJson() const = 0;
  virtual void DoGetParams(double* theta) const = 0;
  virtual void DoSetParams(const double* theta) = 0;
  virtual std::unique_ptr<RecurrentModel> DoClone() const = 0;
  virtual void DoStep(const Eigen::Ref<const Eigen::VectorXd>& chi, const Eigen::Ref<const Eigen::VectorXd>& u,
                      Eigen::Ref<Eigen::VectorXd> chi_next) const = 0;
  virtual void DoStepJacobians(const Eigen::Ref<const Eigen::VectorXd>& chi, const Eigen::Ref<const Eigen::VectorXd>& u,
                               Eigen::Ref<Eigen::VectorXd> chi_next, Eigen::Ref<Eigen::MatrixXd> d_chi,
                               Eigen::Ref<Eigen::MatrixXd> d_u) const = 0;
  virtual void DoOutput(const Eigen::Ref<const Eigen::VectorXd>& chi, Eigen::Ref<Eigen::VectorXd> y) const = 0;
  virtual void DoOutputMap(Eigen::MatrixXd* c_chi, Eigen::VectorXd* b_y) const = 0;
  /// What the class offers beyond the core; a class with the core only returns {}.
  virtual ModelCapabilities DoCapabilities() const = 0;

  // ---- Capabilities: a class overrides what it says it offers (the defaults are never called: the
  // public entry refuses first) ---------------------------------------------------------------------
  virtual std::unique_ptr<ModelSequenceEvaluator> DoMakeSequenceEvaluator() const;  // kSequenceEvaluator
  virtual ModelCertificate DoCertify(double u_max) const;                           // kCertificate
  virtual void DoStabilityResiduals(double u_max, double smoothing, Eigen::VectorXd* residuals,
                                    Eigen::MatrixXd* gradients) const;  // kTrainingPenalty
  virtual Eigen::VectorXd DoStateBound(double u_max) const;             // kInvariantBox
  /// kInvariantBox; the default draws uniformly in the box of StateBound, entry by entry.
  virtual void DoSampleInitialState(double u_max, Rng* rng, Eigen::Ref<Eigen::VectorXd> chi) const;
  /// InitializeForTraining of the class; the default is the generic rule described there.
  virtual void DoInitializeForTraining(const ModelShape& shape, std::uint64_t seed, double u_max, double clearance);
  // kStacking (the defaults: the class cannot be a layer of a stack)
  virtual StackingInfo DoStacking() const;
  virtual void DoStepVjp(const Eigen::Ref<const Eigen::VectorXd>& chi, const Eigen::Ref<const Eigen::VectorXd>& u,
                         const Eigen::Ref<const Eigen::VectorXd>& lambda, Eigen::Ref<Eigen::VectorXd> grad_theta,
                         Eigen::Ref<Eigen::VectorXd> lambda_chi, Eigen::Ref<Eigen::VectorXd> lambda_u) const;
  // Control and description (defaults in model.cpp: no name, the generic kernel, no terminal weight)
  virtual std::string DoClassName() const;
  virtual ModelDescription DoDescription() const;                                         // default: every field empty
  virtual std::unique_ptr<ModelHorizonKernel> DoMakeHorizonKernel(int max_stages) const;  // kHorizonKernel
  virtual TerminalWeight DoControlTerminalWeight(const Eigen::MatrixXd& Q, double q) const;  // kTerminalWeight
};

// ---- Control ----------------------------------------------------------------------------------------

/// The terminal weight of the MPC cost, ‖χ(k+N) − χ̄‖²_{P_χ} on the model's state: a class's own
/// (RecurrentModel::ControlTerminalWeight; the LSTM: the paper's P of eq. mpc:P_matrix on
/// Δ = [‖x − x̄‖, ‖ξ − ξ̄‖], i.e. P_χ = diag(p₁ I, p₂ I)) or the MPC's default
/// (ComputeModelTerminalWeight in issmpc/mpc.h, docs/models.md#terminal-ingredient).
struct TerminalWeight {
  /// state_dim × state_dim, symmetric positive definite; empty: none supplied (a class's hook).
  Eigen::MatrixXd P_chi;
  double q = 0;                        ///< λ_max(Q) it was made for
  double lyapunov_max_eigenvalue = 0;  ///< λ_max of its decrease condition's matrix (< 0: it holds)
  std::string kind;                    ///< a short name, e.g. "lstm_delta_iss", "lyapunov_linearization"
  std::string description;             ///< one line: what it is, what it guarantees
  bool depends_on_target = false;      ///< recomputed at every set-point (the default ingredient)
  /// The class's own figures of it as a JSON object (text) for summary.json (the LSTM:
  /// {"terminal_weight_P": [[p₁, 0], [0, p₂]], "terminal_lyapunov_max_eigenvalue": …}); "" none.
  std::string figures_json;
};

/// The model run over an MPC horizon (single shooting, stages i = 0..N−1), for the MPC problem's cost,
/// adjoint gradient, forward sensitivities and (if has_second_order()) exact Hessian. Arrays are raw,
/// column-major, sized state_dim (χ, λ), n_u (u), state_dim² (A = ∂f/∂χ), state_dim·n_u (B = ∂f/∂u).
/// Every call is allocation-free; the public functions check the stage index only (hot loop).
/// A stage remembers what its last Forward / TangentForward computed (e.g. the gates), which the
/// stage's Backward / TangentBackward use: call them at the same point, after it.
class ModelHorizonKernel {
 public:
  ModelHorizonKernel(int state_dim, int nu, int max_stages);
  virtual ~ModelHorizonKernel() = default;
  ModelHorizonKernel(const ModelHorizonKernel&) = delete;
  ModelHorizonKernel& operator=(const ModelHorizonKernel&) = delete;
  int state_dim() const { return state_dim_; }
  int nu() const { return nu_; }
  int max_stages() const { return max_stages_; }

  /// χ⁺ = f(χ, u) at stage `stage`.
  void Forward(int stage, const double* chi, const double* u, double* chi_next);
  /// χ⁺ and the Jacobians A, B at stage `stage` (remembered as by Forward).
  void ForwardJacobians(int stage, const double* chi, const double* u, double* chi_next, double* A, double* B);
  /// The vector–Jacobian product at the point of the stage's last Forward (χ, u):
  /// adj_chi = Aᵀ adj_next, adj_u = Bᵀ adj_next. adj_chi may alias adj_next.
  void Backward(int stage, const double* chi, const double* u, const double* adj_next, double* adj_chi, double* adj_u);
  /// Whether TangentForward / TangentBackward are implemented (the exact MPC Hessian); false: the
  /// MPC problem is Gauss–Newton only (MpcNlp::has_exact_hessian).
  bool has_second_order() const { return DoHasSecondOrder(); }
  /// Forward mode along a direction, at the point of the stage's last Forward: (χ, χ̇), (u, u̇) →
  /// (χ⁺, χ̇⁺). Throws std::logic_error when !has_second_order().
  void TangentForward(int stage, const double* chi, const double* chi_dot, const double* u, const double* u_dot,
                      double* chi_next, double* chi_next_dot);
  /// The directional derivative of Backward along the direction of the stage's last TangentForward:
  /// (λ⁺, λ̇⁺) → (λ, λ̇) and (g_u, ġ_u), λ = Aᵀλ⁺, g_u = Bᵀλ⁺. adj_chi may alias adj_next and
  /// adj_chi_dot adj_next_dot. Throws std::logic_error when !has_second_order().
  void TangentBackward(int stage, const double* adj_next, const double* adj_next_dot, double* adj_chi,
                       double* adj_chi_dot, double* adj_u, double* adj_u_dot);

 private:
  void CheckStage(const char* function, int stage) const;
  virtual void DoForward(int stage, const double* chi, const double* u, double* chi_next) = 0;
  virtual void DoForwardJacobians(int stage, const double* chi, const double* u, double* chi_next, double* A,
                                  double* B) = 0;
  virtual void DoBackward(int stage, const double* chi, const double* u, const double* adj_next, double* adj_chi,
                          double* adj_u) = 0;
  virtual bool DoHasSecondOrder() const { return false; }
  virtual void DoTangentForward(int stage, const double* chi, const double* chi_dot, const double* u,
                                const double* u_dot, double* chi_next, double* chi_next_dot);
  virtual void DoTangentBackward(int stage, const double* adj_next, const double* adj_next_dot, double* adj_chi,
                                 double* adj_chi_dot, double* adj_u, double* adj_u_dot);
  int state_dim_, nu_, max_stages_;
};

}  // namespace issmpc
