# The framework library: public headers in include/issmpc, implementation in src/.
configure_file(include/issmpc/version.h.in ${PROJECT_BINARY_DIR}/generated/issmpc/version.h @ONLY)
file(GLOB ISSMPC_FRAMEWORK_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)
add_library(issmpc SHARED ${ISSMPC_FRAMEWORK_SOURCES})
add_library(issmpc::issmpc ALIAS issmpc)
target_include_directories(issmpc PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
  $<BUILD_INTERFACE:${PROJECT_BINARY_DIR}/generated>
  $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
target_link_libraries(issmpc PUBLIC Eigen3::Eigen
  PRIVATE yaml-cpp nlohmann_json::nlohmann_json PkgConfig::MATIO ${CMAKE_DL_LIBS} pthread)
target_compile_definitions(issmpc PRIVATE
  ISSMPC_PLUGIN_SUBDIR="${ISSMPC_PLUGIN_SUBDIR}")
target_compile_options(issmpc PRIVATE -Wall -Wextra)
set_target_properties(issmpc PROPERTIES VERSION ${PROJECT_VERSION} SOVERSION ${ISSMPC_PLUGIN_ABI_VERSION})

install(TARGETS issmpc EXPORT issmpcTargets
  LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR}
  ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR}
  INCLUDES DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
install(DIRECTORY include/issmpc DESTINATION ${CMAKE_INSTALL_INCLUDEDIR} FILES_MATCHING PATTERN "*.h")
install(FILES ${PROJECT_BINARY_DIR}/generated/issmpc/version.h DESTINATION ${CMAKE_INSTALL_INCLUDEDIR}/issmpc)
