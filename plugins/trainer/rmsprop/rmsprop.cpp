// trainer/rmsprop: the paper's training algorithm, for a model of any class of the model seam
// (issmpc/model.h) (Section "Identification"): "RMSProp …, using
// randomly picked single experiments as mini-batches", with "an early-stopping rule … when for a
// pre-defined number of epochs the MSE over the validation set does not improve". The loss of a
// mini-batch is MSE_e + the stability penalty (docs/paper-notes.md#loss-sign, docs/paper-notes.md#loss-mse), with its
// exact BPTT gradient (TrainingProblem::ExperimentLoss). The update is TensorFlow/Keras' RMSprop (the paper trained
// with TensorFlow 1.15):
//   v ← ρ v + (1 − ρ) g²,   θ ← θ − lr · g / (√v + ε)                       (momentum = 0)
//   m ← μ m + lr · g / (√v + ε),   θ ← θ − m                                 (momentum μ > 0)
// with v = m = 0 at the start of each restart (Keras' initialisation; TF1's tf.train.RMSPropOptimizer
// started v at 1, which only damps the first few hundred steps).
//
// One epoch is `batches_per_epoch` updates (default: one per training experiment). After each epoch
// the full loss is evaluated and reported to the monitor, which keeps the best model on the
// validation split; the trainer stops on the wall-clock budget, on early stopping, after
// max_iterations epochs, or at once when a loss or gradient becomes non-finite.
#include <Eigen/Core>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <limits>
#include <memory>
#include <string>
#include <vector>

#include "issmpc/options.h"
#include "issmpc/plugin.h"
#include "issmpc/rng.h"
#include "issmpc/text.h"
#include "issmpc/trainer.h"

namespace {

using issmpc::Num;
using issmpc::OptionSpec;
using issmpc::RecurrentModel;
using issmpc::TrainingMonitor;
using issmpc::TrainingProblem;
using issmpc::TrainingStatus;

/// Stream of the mini-batch order, distinct from the streams the framework uses for initial weights
/// (the restart index is added, so every restart draws its own order).
constexpr std::uint64_t kBatchStream = 0x524D5350ULL << 16;  // "RMSP"

std::vector<OptionSpec> Schema() {
  const double kInf = std::numeric_limits<double>::infinity();
  return {
      OptionSpec::Double("learning_rate", 1e-3,
                         "lr: RMSProp step size, normalised units (a parameter moves by at most about "
                         "lr/sqrt(1 - decay) per update); TensorFlow's default 1e-3, also the best of 1e-4..3e-3 "
                         "measured on the paper's pH data set",
                         0.0, kInf, true),
      OptionSpec::Double("decay", 0.9,
                         "rho: forgetting factor of the running mean of squared gradients, "
                         "v <- rho v + (1 - rho) g^2 (TensorFlow: 0.9)",
                         0.0, 0.9999),
      OptionSpec::Double("epsilon", 1e-7, "eps: added to sqrt(v) in the denominator of the step (Keras: 1e-7)", 0.0,
                         1.0, true),
      OptionSpec::Double("momentum", 0.0,
                         "mu: heavy-ball momentum on the scaled step, m <- mu m + lr g / (sqrt(v) + eps), "
                         "theta <- theta - m (0 = plain RMSProp, TensorFlow's default)",
                         0.0, 0.999),
      OptionSpec::Int("early_stopping_epochs", 500,
                      "patience: stop when the validation MSE has not improved for this many epochs (paper, "
                      "Section 'Identification'); 0 = off. On the paper's pH data set the validation MSE "
                      "plateaus for up to ~300 epochs and then improves again, so 50 stops far too early",
                      0, 1e9),
      OptionSpec::Double("gradient_clip_norm", 0.0,
                         "if > 0, a mini-batch gradient longer than this (2-norm) is scaled down to it before "
                         "the update; 0 = off",
                         0.0, kInf),
      OptionSpec::Int("batches_per_epoch", 0,
                      "mini-batches (updates) per epoch, each ONE training experiment drawn uniformly at random "
                      "(seeded by identification.seed and the restart); 0 = the number of training experiments",
                      0, 1e9),
  };
}

class RmspropTrainer final : public issmpc::Trainer {
 public:
  explicit RmspropTrainer(const issmpc::Options& o)
      : learning_rate_(o.GetDouble("learning_rate")),
        decay_(o.GetDouble("decay")),
        epsilon_(o.GetDouble("epsilon")),
        momentum_(o.GetDouble("momentum")),
        clip_norm_(o.GetDouble("gradient_clip_norm")),
        patience_(static_cast<int>(o.GetInt("early_stopping_epochs"))),
        batches_per_epoch_(static_cast<int>(o.GetInt("batches_per_epoch"))) {}

 private:
  TrainingStatus DoTrain(const TrainingProblem& problem, const RecurrentModel& initial, int restart,
                         TrainingMonitor* monitor, std::string* message) override;

  // What the monitor holds after a divergence in `epoch` (it kept the best finite epoch reported).
  static std::string Kept(int epoch) {
    return epoch > 1 ? "the best finite model seen so far is kept"
                     : "no epoch of this restart ended finite (only an earlier restart's model can be kept)";
  }
  std::string Advice() const {
    return " (learning_rate = " + Num(learning_rate_) + ", momentum = " + Num(momentum_) +
           ": lower them, or set gradient_clip_norm)";
  }

  double learning_rate_, decay_, epsilon_, momentum_, clip_norm_;
  int patience_, batches_per_epoch_;
};

TrainingStatus RmspropTrainer::DoTrain(const TrainingProblem& problem, const RecurrentModel& initial, int restart,
                                       TrainingMonitor* monitor, std::string* message) {
  const issmpc::TrainingOptions& opt = problem.options();
  const int num_train = problem.num_train();
  const int batches = batches_per_epoch_ > 0 ? batches_per_epoch_ : num_train;

  // Everything the update loop touches is allocated here, once per restart.
  const std::unique_ptr<RecurrentModel> model = initial.Clone();
  const int P = model->num_params();
  Eigen::VectorXd theta(P), grad(P);
  Eigen::VectorXd mean_sq = Eigen::VectorXd::Zero(P);   // v: running mean of g²
  Eigen::VectorXd velocity = Eigen::VectorXd::Zero(P);  // m: momentum buffer (used when μ > 0)
  model->GetParams(theta);
  issmpc::Rng rng(opt.seed, kBatchStream + static_cast<std::uint64_t>(restart));
  TrainingProblem::LossParts parts;

  for (int epoch = 1; epoch <= opt.max_iterations; ++epoch) {
    int done = 0;
    for (; done < batches; ++done) {
      const int e = static_cast<int>(rng.UniformInt(0, num_train - 1));
      const double batch_loss = problem.ExperimentLoss(*model, e, &grad, &parts);
      if (!std::isfinite(batch_loss) || !grad.allFinite()) {
        // Record the failure in the log (the monitor keeps the best finite model reported before).
        monitor->Report(restart, epoch, *model, std::numeric_limits<double>::quiet_NaN(), parts);
        *message = "epoch " + std::to_string(epoch) + ", mini-batch " + std::to_string(done + 1) +
                   " (training experiment " + std::to_string(e) + "): the " +
                   (std::isfinite(batch_loss) ? "gradient" : "loss") + " became non-finite; " + Kept(epoch) + Advice();
        return TrainingStatus::kNonFiniteLoss;
      }
      if (clip_norm_ > 0) {
        const double norm = grad.norm();
        if (norm > clip_norm_) grad *= clip_norm_ / norm;
      }
      mean_sq.array() = decay_ * mean_sq.array() + (1.0 - decay_) * grad.array().square();
      if (momentum_ > 0) {
        velocity.array() =
            momentum_ * velocity.array() + learning_rate_ * grad.array() / (mean_sq.array().sqrt() + epsilon_);
        theta -= velocity;
      } else {
        theta.array() -= learning_rate_ * grad.array() / (mean_sq.array().sqrt() + epsilon_);
      }
      model->SetParams(theta);  // same sizes: copies, no allocation
      // The budget is also checked between mini-batches, so a long epoch does not overrun it.
      if (monitor->out_of_time()) {
        ++done;
        break;
      }
    }

    const double loss = problem.Loss(*model, nullptr, &parts);
    const bool go_on = monitor->Report(restart, epoch, *model, loss, parts);
    if (!std::isfinite(loss) || !model->AllFinite()) {
      *message = "epoch " + std::to_string(epoch) +
                 ": the training loss became non-finite after the epoch's updates; " + Kept(epoch) + Advice();
      return TrainingStatus::kNonFiniteLoss;
    }
    if (!go_on) {
      *message =
          "wall-clock budget of " + Num(opt.max_wall_time_s) + " s reached in epoch " + std::to_string(epoch) +
          (done < batches ? " (after " + std::to_string(done) + " of " + std::to_string(batches) + " mini-batches)"
                          : "");
      return TrainingStatus::kTimeLimit;
    }
    const int since = monitor->iterations_since_improvement();
    if (patience_ > 0 && since >= patience_) {
      *message = "validation MSE did not improve for " + std::to_string(since) + " epochs (best at epoch " +
                 std::to_string(epoch - since) + "), stopped after epoch " + std::to_string(epoch);
      return TrainingStatus::kEarlyStopped;
    }
  }
  *message = std::to_string(opt.max_iterations) + " epochs of " + std::to_string(batches) + " mini-batches";
  return TrainingStatus::kIterationLimit;
}

}  // namespace

ISSMPC_PLUGIN_ENTRY(registrar) {
  issmpc::PluginDescriptor descriptor;
  descriptor.name = "rmsprop";
  descriptor.description =
      "RMSProp on one random training experiment per mini-batch, early stopping on the validation MSE (the paper's)";
  descriptor.options = Schema();
  registrar.Add<issmpc::Trainer, RmspropTrainer>(std::move(descriptor));
}
