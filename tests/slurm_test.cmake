# slurm: the cluster path against a real single-node Slurm started by the test (tests/slurm/slurm_test.sh,
# docs/cluster.md). Skips (77) where it cannot run (not root, packages missing); CI sets
# ISSMPC_REQUIRE_SLURM=1 so that a skip there fails. scripts/test prints its result line.
if(NOT ISSMPC_SANITIZE)
  add_test(NAME slurm COMMAND bash ${PROJECT_SOURCE_DIR}/tests/slurm/slurm_test.sh ${PROJECT_BINARY_DIR})
  set_tests_properties(slurm PROPERTIES TIMEOUT 300 SKIP_RETURN_CODE 77 LABELS "slurm;integration"
                       RUN_SERIAL TRUE)
endif()
