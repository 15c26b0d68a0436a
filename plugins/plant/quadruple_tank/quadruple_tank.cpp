// plant/quadruple_tank: Johansson's quadruple-tank process (two pumps, four tanks, the two lower levels
// measured), with its minimum-phase (P−) and non-minimum-phase (P+) operating points. The physics is in
// quadruple_tank_model.h; this file adds the options and their checks, the steady state with its
// messages, the fixed-step Runge–Kutta integration and the parameters that may change while it runs.
// docs/plants.md#quadruple-tank.
#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <stdexcept>
#include <string>
#include <vector>

#include "issmpc/error.h"
#include "issmpc/options.h"
#include "issmpc/plant.h"
#include "issmpc/plugin.h"
#include "issmpc/text.h"
#include "quadruple_tank_model.h"

namespace {

using issmpc::Num;
using issmpc::OptionSpec;
using issmpc::PlantResult;
using issmpc::PlantStatus;
using issmpc::quadruple_tank::TankParameters;

/// Johansson (2000), Table 2: the pump gains and valve splits of the two operating points.
struct OperatingPoint {
  const char* name;
  std::array<double, 2> pump_gain_cm3_V_s, valve_split;
};
constexpr OperatingPoint kMinimumPhase{"minimum_phase", {3.33, 3.35}, {0.70, 0.60}};        // P−
constexpr OperatingPoint kNonminimumPhase{"nonminimum_phase", {3.14, 3.29}, {0.43, 0.34}};  // P+

/// The parameters that may change while the plant runs (Plant::SetParameter), with their ranges.
struct ChangeableParameter {
  const char* name;
  double min, max;
  double* (*field)(TankParameters*);
};
const ChangeableParameter kParameters[] = {
    {"gamma1", 0.0, 1.0, [](TankParameters* p) { return &p->valve_split[0]; }},
    {"gamma2", 0.0, 1.0, [](TankParameters* p) { return &p->valve_split[1]; }},
    {"k1_cm3_V_s", 1e-6, 1e3, [](TankParameters* p) { return &p->pump_gain_cm3_V_s[0]; }},
    {"k2_cm3_V_s", 1e-6, 1e3, [](TankParameters* p) { return &p->pump_gain_cm3_V_s[1]; }},
    {"a1_cm2", 1e-6, 1e3, [](TankParameters* p) { return &p->outlet_area_cm2[0]; }},
    {"a2_cm2", 1e-6, 1e3, [](TankParameters* p) { return &p->outlet_area_cm2[1]; }},
    {"a3_cm2", 1e-6, 1e3, [](TankParameters* p) { return &p->outlet_area_cm2[2]; }},
    {"a4_cm2", 1e-6, 1e3, [](TankParameters* p) { return &p->outlet_area_cm2[3]; }},
};

std::vector<OptionSpec> Schema() {
  const char* kPaper = "Johansson (2000), Table 1";
  return {
      OptionSpec::String("operating_point", kMinimumPhase.name,
                         "Johansson (2000), Table 2: minimum_phase (P−: γ = (0.70, 0.60), k = (3.33, 3.35) cm³/(V s), "
                         "at rest at v = (3.00, 3.00) V) or nonminimum_phase (P+: γ = (0.43, 0.34), k = (3.14, 3.29) "
                         "cm³/(V s), at v = (3.15, 3.15) V; γ1 + γ2 < 1 gives a right-half-plane zero). It sets the "
                         "defaults of pump_gains_cm3_V_s and valve_splits.",
                         {kMinimumPhase.name, kNonminimumPhase.name}),
      OptionSpec::DoubleList("tank_areas_cm2", {28.0, 32.0, 28.0, 32.0},
                             std::string("A1…A4: cross-sections of tanks 1…4 (1, 2 below; 3, 4 above), cm²; ") + kPaper,
                             1e-6, 1e6, 4),
      OptionSpec::DoubleList("outlet_areas_cm2", {0.071, 0.057, 0.071, 0.057},
                             std::string("a1…a4: outlet holes of tanks 1…4, cm²; ") + kPaper, 1e-6, 1e3, 4),
      OptionSpec::DoubleList("pump_gains_cm3_V_s", {},
                             "k1, k2: pump gains (flow per volt), cm³/(V s); empty: the operating point's.", 1e-6, 1e3),
      OptionSpec::DoubleList("valve_splits", {},
                             "γ1, γ2: fraction of pump 1's flow into tank 1 (the rest into tank 4) and of pump 2's "
                             "into tank 2 (the rest into tank 3), each in [0, 1]; empty: the operating point's.",
                             0.0, 1.0),
      OptionSpec::Double("sensor_gain_V_cm", 0.50,
                         std::string("k_c: level sensor gain, the outputs are y = k_c (h1, h2) in V; ") + kPaper, 1e-6,
                         1e3),
      OptionSpec::Double("gravity_cm_s2", 981.0, "g, cm/s².", 1e-6, 1e5),
      OptionSpec::DoubleList("v_min_V", {1.5, 1.5},
                             "Lower ends of the admissible pump voltages v1, v2 (excitation, normalisation to u = -1, "
                             "MPC bounds), V; a pump only pushes, so >= 0.",
                             0.0, 1e3, 2),
      OptionSpec::DoubleList(
          "v_max_V", {3.7, 3.7},
          "Upper ends of the admissible pump voltages, V; each above its v_min_V, and low enough that "
          "no tank overflows at rest with both pumps there (the default 3.7 V keeps every level "
          "below 20 cm at both operating points).",
          0.0, 1e3, 2),
      OptionSpec::Double("level_max_cm", 20.0,
                         "Height of the tanks, cm: a level that reaches it overflows, and Advance stops there with "
                         "left_domain (a level cannot go below 0: an empty tank drains nothing).",
                         1e-6, 1e6),
      OptionSpec::Double("integration_step_s", 0.1,
                         "Longest step of the fixed-step Runge–Kutta 4 integration, s; a sample is split into equal "
                         "steps no longer than this (the time constants are tens of seconds: at 0.1 s the levels are "
                         "within 1e-9 cm of a 10× finer integration, tests/plant_quadruple_tank_test.cpp).",
                         1e-6, 1e3),
      OptionSpec::Int("max_steps_per_sample", 1000000,
                      "Most Runge–Kutta steps one Advance() may take; a longer call is refused (invalid_input).", 1,
                      1e9),
  };
}

[[noreturn]] void Refuse(const std::string& what) { throw issmpc::InputError("plant quadruple_tank: " + what); }

std::string Pair(const std::vector<double>& v) { return "(" + Num(v[0]) + ", " + Num(v[1]) + ")"; }

/// An option list must have exactly `n` entries.
void CheckLength(const issmpc::Options& o, const char* key, std::size_t n) {
  const std::vector<double>& v = o.GetDoubleList(key);
  if (v.size() != n) {
    Refuse(std::string(key) + " has " + std::to_string(v.size()) + " entries; it needs " + std::to_string(n) +
           (n == 2 ? " (one per pump), or none for the operating point's" : " (one per tank)"));
  }
}

TankParameters MakeParameters(const issmpc::Options& o) {
  const OperatingPoint& op = o.GetString("operating_point") == kNonminimumPhase.name ? kNonminimumPhase : kMinimumPhase;
  TankParameters p;
  p.pump_gain_cm3_V_s = op.pump_gain_cm3_V_s;
  p.valve_split = op.valve_split;
  CheckLength(o, "tank_areas_cm2", 4);
  CheckLength(o, "outlet_areas_cm2", 4);
  for (int i = 0; i < 4; ++i) {
    p.tank_area_cm2[i] = o.GetDoubleList("tank_areas_cm2")[i];
    p.outlet_area_cm2[i] = o.GetDoubleList("outlet_areas_cm2")[i];
  }
  for (const char* key : {"pump_gains_cm3_V_s", "valve_splits"}) {
    if (o.GetDoubleList(key).empty()) continue;
    CheckLength(o, key, 2);
    auto& field = std::string(key) == "valve_splits" ? p.valve_split : p.pump_gain_cm3_V_s;
    field = {o.GetDoubleList(key)[0], o.GetDoubleList(key)[1]};
  }
  p.sensor_gain_V_cm = o.GetDouble("sensor_gain_V_cm");
  p.gravity_cm_s2 = o.GetDouble("gravity_cm_s2");
  return p;
}

/// The tank (1…4) whose steady level under v is highest, and that level.
int FullestTank(const TankParameters& p, const double v_V[2], double* level_cm) {
  double h[4];
  issmpc::quadruple_tank::SteadyState(p, v_V, h);
  int fullest = 0;
  for (int i = 1; i < 4; ++i)
    if (h[i] > h[fullest]) fullest = i;
  *level_cm = h[fullest];
  return fullest + 1;
}

/// The admissible range is the excitation range, the normalisation and the MPC's bounds, so every
/// input in it must have a steady state below the tanks' height; the levels grow with both
/// voltages, so the highest corner decides.
void RefuseOverflowAtMax(const TankParameters& p, const Eigen::VectorXd& v_max, double level_max_cm) {
  const double v[2] = {v_max[0], v_max[1]};
  double level = 0.0;
  const int tank = FullestTank(p, v, &level);
  if (level < level_max_cm) return;
  Refuse("at v_max_V = (" + Num(v[0]) + ", " + Num(v[1]) + ") V tank " + std::to_string(tank) + " would rest at " +
         Num(level) + " cm, at or above level_max_cm = " + Num(level_max_cm) +
         " cm (the levels grow with v²: lower v_max_V by the factor " + Num(std::sqrt(level_max_cm / level), 4) +
         " or less)");
}

issmpc::PlantInfo MakeInfo(const issmpc::Options& o, const TankParameters& p) {
  const std::vector<double>& lo = o.GetDoubleList("v_min_V");
  const std::vector<double>& hi = o.GetDoubleList("v_max_V");
  CheckLength(o, "v_min_V", 2);
  CheckLength(o, "v_max_V", 2);
  if (!(hi[0] > lo[0] && hi[1] > lo[1])) {
    Refuse("v_max_V = " + Pair(hi) + " V must be above v_min_V = " + Pair(lo) + " V for each pump");
  }
  issmpc::PlantInfo info;
  info.input_names = {"v1", "v2"};
  info.input_units = {"V", "V"};
  info.output_names = {"y1", "y2"};
  info.output_units = {"V", "V"};
  info.state_names = {"h1", "h2", "h3", "h4"};
  info.input_min = Eigen::Vector2d(lo[0], lo[1]);
  info.input_max = Eigen::Vector2d(hi[0], hi[1]);
  RefuseOverflowAtMax(p, info.input_max, o.GetDouble("level_max_cm"));
  for (const auto& c : kParameters) info.parameter_names.emplace_back(c.name);
  return info;
}

class QuadrupleTank final : public issmpc::Plant {
 public:
  explicit QuadrupleTank(const issmpc::Options& o) : QuadrupleTank(o, MakeParameters(o)) {}

 private:
  QuadrupleTank(const issmpc::Options& o, const TankParameters& p)
      : Plant(MakeInfo(o, p)),
        p_(p),
        level_max_cm_(o.GetDouble("level_max_cm")),
        step_s_(o.GetDouble("integration_step_s")),
        max_steps_(o.GetInt("max_steps_per_sample")) {}

  // ---- checks and messages ----------------------------------------------------------------------
  static bool CheckInput(const Eigen::VectorXd& v, PlantResult* r) {
    r->status = PlantStatus::kInvalidInput;
    if (v.size() != 2) {
      r->message = "quadruple_tank takes 2 inputs (v1, v2 in V), got " + std::to_string(v.size());
      return false;
    }
    for (int i = 0; i < 2; ++i) {
      if (!std::isfinite(v[i]) || v[i] < 0.0) {
        r->message = "v" + std::to_string(i + 1) + " = " + Num(v[i]) +
                     " V is not a pump voltage: it must be a finite number >= 0 V (a pump only pushes)";
        return false;
      }
    }
    r->status = PlantStatus::kOk;
    return true;
  }
  static std::string LevelsText(const double* h) {
    return "h1 = " + Num(h[0]) + " cm, h2 = " + Num(h[1]) + " cm, h3 = " + Num(h[2]) + " cm, h4 = " + Num(h[3]) + " cm";
  }
  /// The first tank at or above the tanks' height (1…4), or 0.
  int Overflowing(const double* h) const {
    for (int i = 0; i < 4; ++i)
      if (h[i] >= level_max_cm_) return i + 1;
    return 0;
  }

  // ---- Plant ------------------------------------------------------------------------------------
  PlantResult DoSteadyState(const Eigen::VectorXd& v, Eigen::VectorXd* state) const override {
    PlantResult r;
    if (!CheckInput(v, &r)) return r;
    const double vv[2] = {v[0], v[1]};
    double h[4];
    issmpc::quadruple_tank::SteadyState(p_, vv, h);
    if (const int tank = Overflowing(h)) {
      r.status = PlantStatus::kNoSteadyState;
      r.message = "v = (" + Num(v[0]) + ", " + Num(v[1]) + ") V overflows tank " + std::to_string(tank) +
                  ": its level would rest at " + Num(h[tank - 1]) +
                  " cm, at or above level_max_cm = " + Num(level_max_cm_) + " cm";
      return r;
    }
    *state = Eigen::Map<const Eigen::Vector4d>(h);
    return r;
  }

  PlantResult DoAdvance(const Eigen::VectorXd& v, double t0_s, double t1_s, Eigen::VectorXd* state) override {
    PlantResult r;
    r.time_s = t0_s;
    if (!CheckInput(v, &r)) return r;
    if (state->size() != 4 || !state->allFinite() || state->minCoeff() < 0.0) {
      r.status = PlantStatus::kInvalidInput;
      r.message = "quadruple_tank needs a state of 4 finite levels >= 0 cm (h1, h2, h3, h4)";
      return r;
    }
    const double duration = t1_s - t0_s;
    const double steps = std::ceil(duration / step_s_);
    if (!(steps <= static_cast<double>(max_steps_))) {
      r.status = PlantStatus::kInvalidInput;
      r.message = "a sample of " + Num(duration) + " s needs " + Num(steps) + " Runge–Kutta steps of at most " +
                  Num(step_s_) + " s, more than max_steps_per_sample = " + std::to_string(max_steps_);
      return r;
    }
    const int n = std::max(1, static_cast<int>(steps));
    const double dt = duration / n, vv[2] = {v[0], v[1]};
    double* h = state->data();
    for (int k = 0; k < n; ++k) {
      issmpc::quadruple_tank::Rk4Step(p_, vv, dt, h);
      if (const int tank = Overflowing(h)) {
        r.status = PlantStatus::kLeftDomain;
        r.time_s = t0_s + (k + 1) * dt;
        r.message = "tank " + std::to_string(tank) + " overflowed (level_max_cm = " + Num(level_max_cm_) +
                    " cm) at t = " + Num(r.time_s) + " s with v = (" + Num(v[0]) + ", " + Num(v[1]) + ") V; " +
                    LevelsText(h);
        return r;
      }
    }
    r.time_s = t1_s;
    return r;
  }

  void DoOutput(const Eigen::VectorXd& state, Eigen::VectorXd* y) const override {
    if (state.size() != 4) {
      throw std::invalid_argument("quadruple_tank: the output needs the 4 levels (h1, h2, h3, h4), got size " +
                                  std::to_string(state.size()));
    }
    y->resize(2);
    (*y) << p_.sensor_gain_V_cm * state[0], p_.sensor_gain_V_cm * state[1];
  }

  double DoParameter(int index) const override {
    TankParameters copy = p_;
    return *kParameters[index].field(&copy);
  }

  /// A changed parameter within its range. A change that makes a level reach level_max_cm (a smaller
  /// outlet, say) is not refused: the next Advance stops there with left_domain, as the tank would.
  PlantResult DoSetParameter(int index, double value) override {
    const ChangeableParameter& c = kParameters[index];
    PlantResult r;
    if (!(value >= c.min && value <= c.max)) {
      r.status = PlantStatus::kInvalidInput;
      r.message =
          std::string(c.name) + " = " + Num(value) + " is outside its range [" + Num(c.min) + ", " + Num(c.max) + "]";
      return r;
    }
    *c.field(&p_) = value;
    return r;
  }

  TankParameters p_;
  double level_max_cm_, step_s_;
  std::int64_t max_steps_;
};

}  // namespace

ISSMPC_PLUGIN_ENTRY(registrar) {
  issmpc::PluginDescriptor descriptor;
  descriptor.category = issmpc::PluginCategory::kPlant;
  descriptor.name = "quadruple_tank";
  descriptor.description =
      "Johansson's quadruple-tank process (4 levels h [cm], pumps v1, v2 [V] -> y = k_c (h1, h2) [V]), P- or P+, RK4";
  descriptor.options = Schema();
  registrar.Add<issmpc::Plant, QuadrupleTank>(std::move(descriptor));
}
