# mpc_solver/nlopt: the MPC's bound-constrained NLP (mpc.h, MpcNlp) with one of NLopt's gradient-based
# local algorithms (default LD_SLSQP). NLopt's headers are used only in this folder (docs/architecture.md).
find_package(NLopt REQUIRED)
issmpc_add_plugin(mpc_solver nlopt
  SOURCES nlopt_solver.cpp
  LIBRARIES NLopt::nlopt)
target_compile_options(issmpc_plugin_mpc_solver_nlopt PRIVATE -Wall -Wextra)
