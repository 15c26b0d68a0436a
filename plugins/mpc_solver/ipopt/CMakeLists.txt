# mpc_solver/ipopt: the MPC's bound-constrained NLP (mpc.h, MpcNlp) with Ipopt 3.11's interior-point
# method through its TNLP interface, MUMPS as linear solver. Ipopt's headers are used only in this
# folder (docs/architecture.md: third-party headers only inside the plugin that wraps them).
find_package(PkgConfig REQUIRED)
pkg_check_modules(IPOPT REQUIRED IMPORTED_TARGET ipopt)
issmpc_add_plugin(mpc_solver ipopt
  SOURCES ipopt_solver.cpp
  LIBRARIES PkgConfig::IPOPT)
target_compile_options(issmpc_plugin_mpc_solver_ipopt PRIVATE -Wall -Wextra)
