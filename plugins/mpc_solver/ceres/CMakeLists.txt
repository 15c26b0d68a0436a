# mpc_solver/ceres: the MPC's bound-constrained NLP (mpc.h, MpcNlp) as a bounded nonlinear least-squares
# problem for Ceres Solver's trust-region Levenberg–Marquardt. Ceres is linked privately; its headers
# are used only in this folder (docs/architecture.md).
find_package(Ceres 2.1 REQUIRED)
issmpc_add_plugin(mpc_solver ceres
  SOURCES ceres_solver.cpp
  LIBRARIES Ceres::ceres)
target_compile_options(issmpc_plugin_mpc_solver_ceres PRIVATE -Wall -Wextra)
