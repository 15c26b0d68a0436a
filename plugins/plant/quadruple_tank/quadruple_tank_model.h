#pragma once
// The quadruple-tank process of K. H. Johansson, "The quadruple-tank process: a multivariable
// laboratory process with an adjustable zero", IEEE Trans. Control Systems Technology 8(3), 2000,
// eq. (1): two pumps (v1, v2 in V) feed four tanks (levels h1…h4 in cm); pump 1 feeds tank 1 (fraction
// γ1) and tank 4 (1 − γ1), pump 2 feeds tank 2 (γ2) and tank 3 (1 − γ2); tank 3 drains into tank 1 and
// tank 4 into tank 2; the outputs are the lower levels, y = k_c (h1, h2) in V.
//
//   dh1/dt = (−a1 √(2 g h1) + a3 √(2 g h3) + γ1 k1 v1) / A1
//   dh2/dt = (−a2 √(2 g h2) + a4 √(2 g h4) + γ2 k2 v2) / A2
//   dh3/dt = (−a3 √(2 g h3) + (1 − γ2) k2 v2) / A3
//   dh4/dt = (−a4 √(2 g h4) + (1 − γ1) k1 v1) / A4
//
// An empty tank drains nothing (the outflow of a level ≤ 0 is 0), so with pumps that only push
// (v ≥ 0) a level never falls below 0. Header-only, without framework dependencies: the plugin and
// its tests use it. docs/plants.md#quadruple-tank has the parameters and the operating points.
#include <algorithm>
#include <array>
#include <cmath>

namespace issmpc::quadruple_tank {

struct TankParameters {
  std::array<double, 4> tank_area_cm2{28.0, 32.0, 28.0, 32.0};        ///< A1…A4
  std::array<double, 4> outlet_area_cm2{0.071, 0.057, 0.071, 0.057};  ///< a1…a4
  std::array<double, 2> pump_gain_cm3_V_s{3.33, 3.35};                ///< k1, k2 (P−)
  std::array<double, 2> valve_split{0.70, 0.60};                      ///< γ1, γ2 (P−)
  double sensor_gain_V_cm = 0.50;                                     ///< k_c
  double gravity_cm_s2 = 981.0;                                       ///< g
};

/// Outflow a_i √(2 g h_i) of tank i (0…3), cm³/s; 0 for an empty tank.
inline double Outflow(const TankParameters& p, int i, double level_cm) {
  return level_cm > 0.0 ? p.outlet_area_cm2[i] * std::sqrt(2.0 * p.gravity_cm_s2 * level_cm) : 0.0;
}

/// The pumps' inflows into tanks 1…4, cm³/s: γ1 k1 v1, γ2 k2 v2, (1 − γ2) k2 v2, (1 − γ1) k1 v1.
inline std::array<double, 4> PumpInflows(const TankParameters& p, const double v_V[2]) {
  const double q1 = p.pump_gain_cm3_V_s[0] * v_V[0], q2 = p.pump_gain_cm3_V_s[1] * v_V[1];
  return {p.valve_split[0] * q1, p.valve_split[1] * q2, (1.0 - p.valve_split[1]) * q2, (1.0 - p.valve_split[0]) * q1};
}

/// The right-hand side of eq. (1) at levels h (cm) under pump voltages v (V); dh in cm/s.
inline void Derivatives(const TankParameters& p, const double v_V[2], const double h_cm[4], double dh_cm_s[4]) {
  const std::array<double, 4> in = PumpInflows(p, v_V);
  const double q[4] = {Outflow(p, 0, h_cm[0]), Outflow(p, 1, h_cm[1]), Outflow(p, 2, h_cm[2]), Outflow(p, 3, h_cm[3])};
  dh_cm_s[0] = (-q[0] + q[2] + in[0]) / p.tank_area_cm2[0];
  dh_cm_s[1] = (-q[1] + q[3] + in[1]) / p.tank_area_cm2[1];
  dh_cm_s[2] = (-q[2] + in[2]) / p.tank_area_cm2[2];
  dh_cm_s[3] = (-q[3] + in[3]) / p.tank_area_cm2[3];
}

/// The steady levels under constant v, in closed form: an upper tank's outflow equals its inflow,
/// a_3 √(2 g h3) = (1 − γ2) k2 v2, and a lower tank's outflow equals its pump's share plus the upper
/// tank's outflow, so h = (inflow / a)² / (2 g) for each tank.
inline void SteadyState(const TankParameters& p, const double v_V[2], double h_cm[4]) {
  const std::array<double, 4> in = PumpInflows(p, v_V);
  const double total[4] = {in[0] + in[2], in[1] + in[3], in[2], in[3]};
  for (int i = 0; i < 4; ++i) {
    const double s = total[i] / p.outlet_area_cm2[i];
    h_cm[i] = s * s / (2.0 * p.gravity_cm_s2);
  }
}

/// One classical Runge–Kutta step of length dt_s; a level that the step takes below 0 is set to 0 (a
/// level cannot go below 0, but near h = 0 the square root's slope is unbounded, so a step of a
/// draining tank may overshoot it).
inline void Rk4Step(const TankParameters& p, const double v_V[2], double dt_s, double h_cm[4]) {
  double k1[4], k2[4], k3[4], k4[4], x[4];
  Derivatives(p, v_V, h_cm, k1);
  for (int i = 0; i < 4; ++i) x[i] = h_cm[i] + 0.5 * dt_s * k1[i];
  Derivatives(p, v_V, x, k2);
  for (int i = 0; i < 4; ++i) x[i] = h_cm[i] + 0.5 * dt_s * k2[i];
  Derivatives(p, v_V, x, k3);
  for (int i = 0; i < 4; ++i) x[i] = h_cm[i] + dt_s * k3[i];
  Derivatives(p, v_V, x, k4);
  for (int i = 0; i < 4; ++i) {
    h_cm[i] = std::max(0.0, h_cm[i] + dt_s / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]));
  }
}

}  // namespace issmpc::quadruple_tank
