# mpc_solver/projected_newton: Bertsekas' projected Newton method on the MPC's bound-constrained NLP
# (mpc.h, MpcNlp); Eigen only, no third-party solver.
issmpc_add_plugin(mpc_solver projected_newton
  SOURCES projected_newton_solver.cpp)
target_compile_options(issmpc_plugin_mpc_solver_projected_newton PRIVATE -Wall -Wextra)
