# Runs by ctest (tests/layers_test.cmake): builds one probe target and checks the outcome.
#   -DBUILD_DIR=<build folder> -DTARGET=<probe target> -DEXPECT=fail|pass [-DMESSAGE=<regex>]
execute_process(COMMAND ${CMAKE_COMMAND} --build ${BUILD_DIR} --target ${TARGET}
                RESULT_VARIABLE rc OUTPUT_VARIABLE out ERROR_VARIABLE err)
set(all "${out}${err}")
if(EXPECT STREQUAL "fail")
  if(rc EQUAL 0)
    message(FATAL_ERROR "${TARGET} built, but an include that climbs a layer must fail to build:\n${all}")
  endif()
  if(MESSAGE AND NOT all MATCHES "${MESSAGE}")
    message(FATAL_ERROR "${TARGET} failed, but not with '${MESSAGE}':\n${all}")
  endif()
  message(STATUS "${TARGET}: refused as it should be")
else()
  if(NOT rc EQUAL 0)
    message(FATAL_ERROR "${TARGET} should build (a same-layer include):\n${all}")
  endif()
  message(STATUS "${TARGET}: built as it should")
endif()
