# cmake -P script of the plugin_abi test (tests/plugin_abi_test.cmake): the plugin ABI fingerprint
# covers the seam and nothing else.
#   -DSOURCE=<repository root> -DBUILD_ABI=<the build's fingerprint> -DVERSION=<framework version> -DWORK=<scratch>
# 1. The build's fingerprint is the one of the seam headers (issmpc_plugin_abi_inputs), and no input
#    lies under plugins/.
# 2. A copy of the tree whose GRU class library changed (a member added to GruModel in issmpc/gru.h,
#    a line in gru.cpp) has the same fingerprint: the modules built before it still load; the class
#    library's own soname moves (the modules that link it are refused).
# 3. A copy whose seam header issmpc/model.h changed (a member added to RecurrentModel) has another
#    one: every module built before it is refused (the loader compares fingerprints, plugin.cpp).
cmake_minimum_required(VERSION 3.20)
include(${SOURCE}/cmake/issmpcAbi.cmake)
function(fail what)
  message(FATAL_ERROR "plugin_abi: ${what}")
endfunction()

issmpc_plugin_abi_inputs(inputs ${SOURCE})
issmpc_plugin_abi_fingerprint(abi ${VERSION} ${inputs})
if(NOT abi STREQUAL BUILD_ABI)
  fail("the fingerprint of the seam headers is ${abi}, the build's ${BUILD_ABI}")
endif()
list(LENGTH inputs n)
foreach(f ${inputs})
  if(f MATCHES "/plugins/")
    fail("the fingerprint hashes a plugin's file: ${f}")
  endif()
endforeach()
message(STATUS "plugin_abi: ${n} seam files, fingerprint ${abi} (the build's)")

file(REMOVE_RECURSE ${WORK})
file(COPY ${SOURCE}/framework/include DESTINATION ${WORK}/framework)
file(COPY ${SOURCE}/plugins/model/gru DESTINATION ${WORK}/plugins/model)
function(edit file from to)
  file(READ ${file} text)
  string(FIND "${text}" "${from}" at)
  if(at LESS 0)
    fail("cannot edit ${file}: '${from}' is not in it")
  endif()
  string(REPLACE "${from}" "${to}" text "${text}")
  file(WRITE ${file} "${text}")
endfunction()
file(GLOB gru_headers ${WORK}/plugins/model/gru/include/issmpc/*.h)
issmpc_plugin_abi_fingerprint(gru_soname_before ${abi} ${gru_headers})
edit(${WORK}/plugins/model/gru/include/issmpc/gru.h "  int nx_ = 0, nu_ = 0, ny_ = 0;"
     "  int nx_ = 0, nu_ = 0, ny_ = 0;\n  double added_by_plugin_abi_test_ = 0;")
edit(${WORK}/plugins/model/gru/gru.cpp "namespace issmpc {" "namespace issmpc {\n// changed by the plugin_abi test")
issmpc_plugin_abi_inputs(inputs ${WORK})
issmpc_plugin_abi_fingerprint(after_class ${VERSION} ${inputs})
if(NOT after_class STREQUAL abi)
  fail("a change of the GRU class library moved the fingerprint ${abi} -> ${after_class}")
endif()
message(STATUS "plugin_abi: GRU class library changed (issmpc/gru.h, gru.cpp): fingerprint still ${after_class}")
# ... while the class library's own soname (issmpc_add_class_library) moves with its headers, so a
# module built against the old gru.h would ask for the old library and be refused.
issmpc_plugin_abi_fingerprint(gru_soname_after ${abi} ${gru_headers})
if(gru_soname_after STREQUAL gru_soname_before)
  fail("the GRU class library's soname ${gru_soname_before} did not change with its header")
endif()
message(STATUS "plugin_abi: libissmpc_model_gru.so.${gru_soname_before} -> .so.${gru_soname_after}")

edit(${WORK}/framework/include/model/issmpc/model.h "  ModelShape shape_{0, 0, {}};"
     "  ModelShape shape_{0, 0, {}};\n  double added_by_plugin_abi_test_ = 0;")
issmpc_plugin_abi_fingerprint(after_seam ${VERSION} ${inputs})
if(after_seam STREQUAL abi)
  fail("a change of the seam header issmpc/model.h left the fingerprint at ${abi}")
endif()
message(STATUS "plugin_abi: seam header issmpc/model.h changed: fingerprint ${abi} -> ${after_seam}")
file(REMOVE_RECURSE ${WORK})
