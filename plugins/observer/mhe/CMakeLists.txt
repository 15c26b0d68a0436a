# observer/mhe: moving-horizon estimation on the model state χ; the window's least-squares NLP is solved by an
# mpc_solver plugin, created by name through the registry (the solver seam of issmpc/mpc.h, no plugin included).
issmpc_add_plugin(observer mhe
  SOURCES mhe.cpp mhe_problem.cpp)
target_compile_options(issmpc_plugin_observer_mhe PRIVATE -Wall -Wextra)
