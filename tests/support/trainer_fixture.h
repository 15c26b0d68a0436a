#pragma once
// What the trainer tests share: the training options for the teacher LSTM's data set
// (teacher_lstm.h), a trainer plugin of the build with options given as text (checked against its
// schema as a scenario's trainer.options would be), and the checks every training result must pass.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include "issmpc/dataset.h"
#include "issmpc/certificate.h"
#include "issmpc/error.h"
#include "issmpc/lstm.h"
#include "issmpc/model.h"
#include "issmpc/options.h"
#include "issmpc/plugin.h"
#include "issmpc/trainer.h"
#include "support/plugin_options.h"
#include "test_util.h"

namespace issmpc::test {

/// Small, fast and seeded: washout 20, seed 3, 100 iterations, 60 s, one restart, one thread.
inline TrainingOptions TeacherTrainingOptions(int nx) {
  TrainingOptions o;
  o.nx = nx;
  o.washout_steps = 20;
  o.seed = 3;
  o.max_iterations = 100;
  o.max_wall_time_s = 60;
  o.restarts = 1;
  o.jobs = 1;
  return o;
}

/// The options of trainer `name` from text values, as the scenario's section trainer.options.
inline Options ParseTrainerKeys(const std::string& name, const KeyValues& kv) {
  return ParsePluginOptions(PluginCategory::kTrainer, name, kv, "trainer.options");
}

inline std::unique_ptr<Trainer> MakeTrainer(const std::string& name, const KeyValues& kv) {
  return BuildRegistry().Create<Trainer>(name, ParseTrainerKeys(name, kv));
}

inline TrainingResult RunTrainer(const std::string& name, const Dataset& ds, const TrainingOptions& topt,
                                 const KeyValues& kv) {
  const TrainingProblem problem(ds, topt, BuildRegistry());
  return MakeTrainer(name, kv)->Train(problem);
}

/// θ of a model of any class.
inline Eigen::VectorXd Params(const RecurrentModel& m) {
  Eigen::VectorXd theta(m.num_params());
  m.GetParams(theta);
  return theta;
}

/// The LSTM a model of class lstm holds (its θ is LstmModel's layout, plugins/model/lstm).
inline LstmModel LstmOf(const RecurrentModel& m) {
  EXPECT_EQ(m.shape().layers.size(), 1u);
  LstmModel lstm(m.shape().layers.at(0), m.nu(), m.ny());
  EXPECT_EQ(lstm.num_params(), m.num_params());
  const Eigen::VectorXd theta = Params(m);
  lstm.SetParams(theta.data());
  return lstm;
}

/// What every result promises: one log entry per iteration; a usable model is finite.
inline void ExpectConsistent(const TrainingResult& r) {
  EXPECT_EQ(r.iterations, static_cast<int>(r.log.size()));
  if (r.usable()) {
    EXPECT_TRUE(r.model->AllFinite());
    EXPECT_TRUE(std::isfinite(r.best_validation_mse));
  }
}

/// A usable run stopped by its wall-clock budget of `budget_s`, no later than `at_most_s`.
inline void ExpectStoppedByWallClock(const TrainingResult& r, double budget_s, double at_most_s) {
  ExpectConsistent(r);
  ASSERT_TRUE(r.usable()) << r.message;
  EXPECT_EQ(r.status, TrainingStatus::kTimeLimit) << r.message;
  EXPECT_GE(r.wall_time_s, budget_s);
  EXPECT_LT(r.wall_time_s, at_most_s);
  EXPECT_GT(r.iterations, 0);
  EXPECT_NE(r.message.find("wall-clock budget"), std::string::npos) << r.message;
}

/// Bit-identical runs: the same weights and the same loss at every iteration.
inline void ExpectIdenticalRuns(const TrainingResult& a, const TrainingResult& b) {
  EXPECT_EQ(Params(*a.model), Params(*b.model));
  ASSERT_EQ(a.log.size(), b.log.size());
  for (std::size_t i = 0; i < a.log.size(); ++i) EXPECT_EQ(a.log[i].loss, b.log[i].loss) << i;
}

/// Early stopping after `patience` iterations without a better validation MSE: the last `patience`
/// log entries do not beat the best one before them.
inline void ExpectStoppedAfterNoImprovement(const TrainingResult& r, int patience) {
  ASSERT_GT(static_cast<int>(r.log.size()), patience);
  double best_before = INFINITY;
  for (std::size_t i = 0; i + patience < r.log.size(); ++i)
    best_before = std::min(best_before, r.log[i].validation_mse);
  for (std::size_t i = r.log.size() - patience; i < r.log.size(); ++i) {
    EXPECT_GE(r.log[i].validation_mse, best_before - 1e-12);
  }
}

/// The plugin's options by name; every one is documented.
inline std::map<std::string, const OptionSpec*> DocumentedOptions(const PluginDescriptor& d) {
  EXPECT_EQ(d.category, PluginCategory::kTrainer);
  EXPECT_FALSE(d.description.empty());
  std::map<std::string, const OptionSpec*> by_name;
  for (const OptionSpec& s : d.options) {
    by_name[s.name] = &s;
    EXPECT_FALSE(s.doc.empty()) << s.name;
  }
  return by_name;
}

/// A value trainer `name` must refuse, and what its message must name.
struct RejectedKey {
  std::string key, value, expect;
};
/// Each case is refused with an InputError naming the key and the section trainer.options.
inline void ExpectRejected(const std::string& name, const std::vector<RejectedKey>& cases) {
  for (const RejectedKey& c : cases) {
    SCOPED_TRACE(c.key + " = " + c.value);
    try {
      ParseTrainerKeys(name, {{c.key, c.value}});
      ADD_FAILURE() << "accepted";
    } catch (const InputError& e) {
      const std::string what = e.what();
      EXPECT_NE(what.find(c.expect), std::string::npos) << what;
      EXPECT_NE(what.find("trainer.options"), std::string::npos) << what;
    }
  }
}

}  // namespace issmpc::test
