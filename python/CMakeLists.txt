# The Python module issmpc (docs/python.md): the C++ core _issmpc (pybind11) and the pure-Python
# package python/issmpc/, both laid out in <build>/python/issmpc so that PYTHONPATH=<build>/python
# imports the build's module. Debian's python3 (/usr/bin/python3, with python3-numpy and
# python3-torch from apt) is the interpreter: a pyenv or venv python on PATH has neither package.
if(NOT DEFINED Python3_EXECUTABLE AND EXISTS /usr/bin/python3)
  set(Python3_EXECUTABLE /usr/bin/python3)
endif()
find_package(Python3 COMPONENTS Interpreter Development.Module)
set(PYBIND11_FINDPYTHON ON)
find_package(pybind11 CONFIG QUIET)
if(NOT Python3_FOUND OR NOT pybind11_FOUND)
  message(WARNING "issmpc: the Python module is not built: it needs python3-dev and pybind11-dev "
                  "(scripts/setup installs them)")
  return()
endif()
message(STATUS "issmpc: Python module for ${Python3_EXECUTABLE} (${Python3_VERSION}), pybind11 ${pybind11_VERSION}")

set(ISSMPC_PYTHON_DIR ${PROJECT_BINARY_DIR}/python/issmpc)
pybind11_add_module(issmpc_python MODULE
  src/module.cpp src/bind_model.cpp src/bind_plant.cpp src/bind_control.cpp src/bind_run.cpp)
set_target_properties(issmpc_python PROPERTIES
  OUTPUT_NAME _issmpc
  LIBRARY_OUTPUT_DIRECTORY ${ISSMPC_PYTHON_DIR}
  # $ORIGIN/lib first: an installed package (pip install, setup.py) carries the library there; in the
  # build tree that folder does not exist and the build's lib is found.
  BUILD_RPATH "$ORIGIN/lib;${PROJECT_BINARY_DIR}/lib")
target_link_libraries(issmpc_python PRIVATE issmpc nlohmann_json::nlohmann_json)
target_compile_definitions(issmpc_python PRIVATE ISSMPC_PYTHON_PLUGIN_DIR="${ISSMPC_BUILD_PLUGIN_DIR}")
target_compile_options(issmpc_python PRIVATE -Wall -Wextra)
# The plugins are loaded at the first use of the registry: build them with the module.
get_property(ISSMPC_PLUGIN_TARGETS GLOBAL PROPERTY ISSMPC_PLUGIN_TARGETS)
if(ISSMPC_PLUGIN_TARGETS)
  add_dependencies(issmpc_python ${ISSMPC_PLUGIN_TARGETS})
endif()

file(GLOB ISSMPC_PY_FILES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/issmpc/*.py)
foreach(f ${ISSMPC_PY_FILES})
  get_filename_component(n ${f} NAME)
  configure_file(${f} ${ISSMPC_PYTHON_DIR}/${n} COPYONLY)
endforeach()
set(ISSMPC_PYTHON_EXECUTABLE ${Python3_EXECUTABLE} PARENT_SCOPE)
set(ISSMPC_PYTHON_BUILT ON PARENT_SCOPE)
