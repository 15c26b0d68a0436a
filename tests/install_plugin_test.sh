#!/usr/bin/env bash
# The install + out-of-tree plugin flow, end to end (registered with ctest by install_plugin_test.cmake):
#   1. cmake --install <build> --prefix <work>/prefix
#   2. configure + build docs/examples/hello_plant against that prefix (find_package(issmpc))
#   3. <prefix>/bin/issmpc plugins --json, ISSMPC_PLUGIN_PATH=<example build>: hello_plant and the
#      installed ph_reactor (found next to the installed executable) are both listed under "plant"
#   4. <prefix>/bin/issmpc steady-state --plant hello_plant --input 2 --json: x = y = K·u = 2
#   5. a module of another plugin ABI fingerprint (tests/fixtures/wrong_abi_plugin.cpp) is refused with
#      a warning that names both fingerprints and says "rebuild", and the other plugins still load
#   6. the fingerprint follows the headers: recomputed from a copy of framework/include it is the
#      installed one; after an edit of plant.h it is another, and hello_plant built against an
#      installation with that edited header (and its fingerprint) is refused by the installed issmpc;
#      a run of a scenario that uses it exits 2 naming the refused module, and leaves no run folder
#   7. `issmpc plugins` warns about a module file given as a folder and lists each module with its
#      version, fingerprint and status
#   8. docs/examples/projected_gradient_solver built against the install passes `issmpc conformance
#      mpc_solver projected_gradient` (exit 0; --json, --only; bad --set/--only are exit 2); its wrong
#      variants (PROJECTED_GRADIENT_DEFECT=solved_early, out_of_bounds) exit 1 naming the failed checks
#   9. docs/examples/hello_model (the model class tanh_rnn) built against the install passes `issmpc
#      conformance model tanh_rnn`; its wrong variant (TANH_RNN_DEFECT=gradient) fails the gradient
#      check; `issmpc certify` reads a model file of class tanh_rnn through the module
# Usage: install_plugin_test.sh <build dir> <source dir> <work dir> [cmake executable]
set -euo pipefail

if [[ $# -lt 3 ]]; then
  echo "usage: $0 <build dir> <source dir> <work dir> [cmake]" >&2
  exit 2
fi
build_dir=$(cd "$1" && pwd)
source_dir=$(cd "$2" && pwd)
work=$3
cmake_cmd=${4:-cmake}

step() { echo "== install_plugin_test: $*"; }
fail() {
  echo "install_plugin_test: FAILED: $*" >&2
  exit 1
}
# run <log> <command...>: runs a command with its output in <log>; shows the log when it fails.
run() {
  local log=$1
  shift
  if ! "$@" >"$log" 2>&1; then
    echo "--- $log" >&2
    cat "$log" >&2
    fail "command failed: $*"
  fi
}

# capture <out> <err> <command...>: runs a command, stdout/stderr to files, its exit status in $status.
status=0
capture() {
  local out=$1 err=$2
  shift 2
  set +e
  "$@" >"$out" 2>"$err"
  status=$?
  set -e
}

# A fresh work folder (under the ctest binary dir) each time; never anything outside it.
case "$work" in
  "" | "/" | "$build_dir" | "$source_dir") fail "refusing to use '$work' as the work folder" ;;
esac
rm -rf "$work"
mkdir -p "$work"
work=$(cd "$work" && pwd)
prefix=$work/prefix
# Plugins from the environment must not leak into what this test checks.
unset ISSMPC_PLUGIN_PATH

# Compiler flags of the main build (e.g. the sanitizer flags of build-sanitize/) go to the
# out-of-tree builds too, so they link against the installed library the same way.
cache_value() { sed -n "s/^$1:[A-Z]*=//p" "$build_dir/CMakeCache.txt"; }
build_type=$(cache_value CMAKE_BUILD_TYPE)
cxx_compiler=$(cache_value CMAKE_CXX_COMPILER)
sanitize=$(cache_value ISSMPC_SANITIZE)
extra_flags=()
# The main build's compiler launcher (ccache, scripts/setup) too, when it has one.
launcher=$(cache_value CMAKE_CXX_COMPILER_LAUNCHER)
[[ -z "$launcher" ]] || extra_flags+=("-DCMAKE_CXX_COMPILER_LAUNCHER=$launcher")
if [[ "$sanitize" == "ON" ]]; then
  extra_flags+=("-DCMAKE_CXX_FLAGS=-fsanitize=address,undefined -fno-omit-frame-pointer"
               "-DCMAKE_MODULE_LINKER_FLAGS=-fsanitize=address,undefined")
fi

# json_check <file> <cmake code>: evaluates CMake code with the file's text in ${json}; the code
# calls message(FATAL_ERROR ...) to fail. CMake's string(JSON) keeps the test free of python/jq.
json_check() {
  local file=$1 code=$2 script=$work/check.cmake
  {
    echo "cmake_minimum_required(VERSION 3.20)"
    echo "file(READ [[$file]] json)"
    echo "$code"
  } >"$script"
  "$cmake_cmd" -P "$script" || fail "check on $file failed (see the message above)"
}
# A CMake helper for json_check: has_name(<category>, <name>) fails unless the plugin is listed.
has_name_fn='
function(has_name category name)
  string(JSON n LENGTH "${json}" ${category})
  set(found "")
  if(n GREATER 0)
    math(EXPR last "${n} - 1")
    foreach(i RANGE ${last})
      string(JSON nm GET "${json}" ${category} ${i} name)
      list(APPEND found ${nm})
    endforeach()
  endif()
  if(NOT name IN_LIST found)
    message(FATAL_ERROR "${category} plugin ${name} not listed (listed: ${found})")
  endif()
  message(STATUS "listed: ${category} ${name}")
endfunction()
'

step "1. install $build_dir into $prefix"
[[ -x "$build_dir/bin/issmpc" ]] || fail "$build_dir/bin/issmpc not found: build the project first"
run "$work/install.log" "$cmake_cmd" --install "$build_dir" --prefix "$prefix"
for f in bin/issmpc lib/libissmpc.so lib/cmake/issmpc/issmpcConfig.cmake lib/cmake/issmpc/issmpcPlugin.cmake \
         include/issmpc/plugin.h include/issmpc/version.h lib/issmpc/plugins/issmpc_plugin_plant_ph_reactor.so; do
  [[ -e "$prefix/$f" ]] || fail "installed tree lacks $f"
done
issmpc=$prefix/bin/issmpc
# An in-tree copy of the example (plugins/plant/hello_plant/, docs/writing-a-plugin.md section 8)
# would be installed too and shadow the out-of-tree module this test is about: drop it from the
# temporary prefix.
in_tree_copy=$prefix/lib/issmpc/plugins/issmpc_plugin_plant_hello_plant.so
if [[ -e "$in_tree_copy" ]]; then
  echo "note: removing the installed in-tree hello_plant ($in_tree_copy) so the out-of-tree one is tested"
  rm -f "$in_tree_copy"
fi

step "2. build docs/examples/hello_plant against the installed package"
example_build=$work/hello_plant-build
run "$work/hello_configure.log" "$cmake_cmd" -S "$source_dir/docs/examples/hello_plant" -B "$example_build" \
  -DCMAKE_PREFIX_PATH="$prefix" -DCMAKE_BUILD_TYPE="${build_type:-Release}" -DCMAKE_CXX_COMPILER="$cxx_compiler" \
  "${extra_flags[@]}"
grep -qF "issmpc_DIR:PATH=$prefix/" "$example_build/CMakeCache.txt" ||
  fail "find_package(issmpc) did not pick the installed package in $prefix ($(grep issmpc_DIR "$example_build/CMakeCache.txt"))"
run "$work/hello_build.log" "$cmake_cmd" --build "$example_build" -j2
module=$example_build/issmpc_plugin_plant_hello_plant.so
[[ -f "$module" ]] || fail "$module was not built (ISSMPC_PLUGIN_OUTPUT_DIR)"

step "3. issmpc plugins --json with ISSMPC_PLUGIN_PATH=$example_build"
capture "$work/plugins.json" "$work/plugins.err" env ISSMPC_PLUGIN_PATH="$example_build" "$issmpc" plugins --json
if [[ $status -ne 0 ]]; then
  cat "$work/plugins.err" >&2
  fail "issmpc plugins --json exited with $status"
fi
if [[ -s "$work/plugins.err" ]]; then
  cat "$work/plugins.err" >&2
  fail "issmpc plugins printed warnings"
fi
json_check "$work/plugins.json" "$has_name_fn
foreach(cat plant trainer observer mpc_solver load_errors)
  string(JSON t TYPE \"\${json}\" \${cat})
  if(NOT t STREQUAL ARRAY)
    message(FATAL_ERROR \"key \${cat} is \${t}, expected an array\")
  endif()
endforeach()
string(JSON nerr LENGTH \"\${json}\" load_errors)
if(NOT nerr EQUAL 0)
  message(FATAL_ERROR \"load_errors is not empty: \${json}\")
endif()
has_name(plant hello_plant)
has_name(plant ph_reactor)
string(JSON n LENGTH \"\${json}\" plant)
math(EXPR last \"\${n} - 1\")
foreach(i RANGE \${last})
  string(JSON nm GET \"\${json}\" plant \${i} name)
  string(JSON mod GET \"\${json}\" plant \${i} module)
  if(nm STREQUAL hello_plant AND NOT mod STREQUAL [[$module]])
    message(FATAL_ERROR \"hello_plant loaded from \${mod}, expected $module\")
  endif()
  if(nm STREQUAL ph_reactor AND NOT mod MATCHES [[^$prefix/lib/issmpc/plugins/]])
    message(FATAL_ERROR \"ph_reactor loaded from \${mod}, expected the installed plugin folder $prefix/lib/issmpc/plugins\")
  endif()
  if(nm STREQUAL hello_plant)
    string(JSON opts GET \"\${json}\" plant \${i} options)
    string(JSON o0 GET \"\${opts}\" 0 name)
    string(JSON o1 GET \"\${opts}\" 1 name)
    if(NOT o0 STREQUAL gain OR NOT o1 STREQUAL time_constant_s)
      message(FATAL_ERROR \"hello_plant options are \${opts}\")
    endif()
  endif()
endforeach()"

step "4. issmpc steady-state --plant hello_plant --input 2 --json"
capture "$work/ss.json" "$work/ss.err" env ISSMPC_PLUGIN_PATH="$example_build" \
  "$issmpc" steady-state --plant hello_plant --input 2 --json
[[ $status -eq 0 ]] || fail "issmpc steady-state exited with $status: $(cat "$work/ss.err")"
json_check "$work/ss.json" "
string(JSON plant GET \"\${json}\" plant)
string(JSON u GET \"\${json}\" input u)
string(JSON x GET \"\${json}\" state x)
string(JSON y GET \"\${json}\" output y)
message(STATUS \"plant=\${plant} u=\${u} x=\${x} y=\${y}\")
if(NOT plant STREQUAL hello_plant OR NOT u EQUAL 2 OR NOT x EQUAL 2 OR NOT y EQUAL 2)
  message(FATAL_ERROR \"expected hello_plant with u = x = y = 2 (gain 1), got \${json}\")
endif()"
# An option changes the result: gain 3 -> x = 6.
capture "$work/ss3.json" "$work/ss3.err" env ISSMPC_PLUGIN_PATH="$example_build" \
  "$issmpc" steady-state --plant hello_plant --input 2 --option gain=3 --json
[[ $status -eq 0 ]] || fail "issmpc steady-state --option gain=3 exited with $status: $(cat "$work/ss3.err")"
json_check "$work/ss3.json" "
string(JSON y GET \"\${json}\" output y)
if(NOT y EQUAL 6)
  message(FATAL_ERROR \"gain=3, u=2: expected y = 6, got \${json}\")
endif()"
# A bad option is an input error (exit 2) naming the key.
capture /dev/null "$work/bad_option.err" env ISSMPC_PLUGIN_PATH="$example_build" \
  "$issmpc" steady-state --plant hello_plant --input 2 --option time_constant_s=0
[[ $status -eq 2 ]] || fail "time_constant_s=0: expected exit status 2, got $status"
grep -q "time_constant_s" "$work/bad_option.err" || fail "time_constant_s=0: message does not name the key: $(cat "$work/bad_option.err")"

# The installation's plugin ABI fingerprint, as `issmpc plugins --json` reports it.
json_check "$work/plugins.json" "
string(JSON abi GET \"\${json}\" framework plugin_abi_fingerprint)
file(WRITE [[$work/abi.txt]] \"\${abi}\")
message(STATUS \"plugin ABI fingerprint \${abi}\")"
abi=$(cat "$work/abi.txt")
[[ "$abi" =~ ^[0-9a-f]{16}$ ]] || fail "the plugin ABI fingerprint '$abi' is not 16 hex digits"
grep -qF "#define ISSMPC_PLUGIN_ABI \"$abi\"" "$prefix/include/issmpc/version.h" ||
  fail "the installed issmpc/version.h does not hold the fingerprint $abi"

# plugin_list <file>: the plugins part of `issmpc plugins` output, without the search report after it
# ("plugin folders searched:", "modules ...:"), which names refused modules too.
plugin_list() { sed '/^plugin folders searched:$/,$d' "$1"; }

# expect_refused <tag> <plugin path> <module> <its fingerprint>: `issmpc plugins` with that
# ISSMPC_PLUGIN_PATH exits 0 and warns that <module> is refused, naming both fingerprints and saying
# to rebuild; the output is in $work/<tag>.out and $work/<tag>.err.
expect_refused() {
  local tag=$1 path=$2 module=$3 module_abi=$4
  capture "$work/$tag.out" "$work/$tag.err" env ISSMPC_PLUGIN_PATH="$path" "$issmpc" plugins
  if [[ $status -ne 0 ]]; then
    cat "$work/$tag.err" >&2
    fail "issmpc plugins exited with $status (a refused module must only warn)"
  fi
  echo "stderr of issmpc plugins:"
  sed 's/^/  /' "$work/$tag.err"
  grep -q "warning" "$work/$tag.err" || fail "no warning printed for $module"
  grep -qF "$module" "$work/$tag.err" || fail "the warning does not name the module $module"
  grep -q "plugin ABI fingerprint $module_abi" "$work/$tag.err" || fail "the warning does not name the module's fingerprint $module_abi"
  grep -q "plugin ABI fingerprint $abi" "$work/$tag.err" || fail "the warning does not name this framework's fingerprint $abi"
  grep -q "rebuild the module against this framework" "$work/$tag.err" || fail "the warning does not say to rebuild"
  grep -q "ph_reactor" "$work/$tag.out" || fail "ph_reactor no longer listed next to the refused module"
}

step "5. a module built for another plugin ABI fingerprint is refused"
wrong=$work/wrong_abi
mkdir -p "$wrong/src"
cp "$source_dir/tests/fixtures/wrong_abi_plugin.cpp" "$wrong/src/"
cat >"$wrong/src/CMakeLists.txt" <<'EOF'
cmake_minimum_required(VERSION 3.20)
project(wrong_abi_plugin LANGUAGES CXX)
set(CMAKE_CXX_STANDARD 17)
find_package(issmpc REQUIRED)
set(ISSMPC_PLUGIN_OUTPUT_DIR ${PROJECT_BINARY_DIR}/plugins)
issmpc_add_plugin(plant wrong_abi SOURCES wrong_abi_plugin.cpp)
EOF
run "$work/wrong_configure.log" "$cmake_cmd" -S "$wrong/src" -B "$wrong/build" -DCMAKE_PREFIX_PATH="$prefix" \
  -DCMAKE_BUILD_TYPE="${build_type:-Release}" -DCMAKE_CXX_COMPILER="$cxx_compiler" "${extra_flags[@]}"
run "$work/wrong_build.log" "$cmake_cmd" --build "$wrong/build" -j2
wrong_module=$wrong/build/plugins/issmpc_plugin_plant_wrong_abi.so
[[ -f "$wrong_module" ]] || fail "$wrong_module was not built"
expect_refused wrong "$wrong/build/plugins:$example_build" "$wrong_module" 0123456789abcdef
if grep -q "wrong_abi_registered" "$work/wrong.out" "$work/wrong.err"; then
  fail "the loader called issmpc_register_plugins of a module with another ABI"
fi
grep -q "hello_plant" "$work/wrong.out" || fail "hello_plant no longer listed next to the refused module"
if plugin_list "$work/wrong.out" | grep -q "wrong_abi"; then fail "the refused module's plugin is listed"; fi

step "6. a module built against a changed public header is refused"
# fingerprint <include dir> <version>: the fingerprint cmake/issmpcAbi.cmake computes over a copy of
# framework/include laid out as in the source tree (<layer>/issmpc/*.h, core/issmpc/version.h.in).
fingerprint() {
  local script=$work/fingerprint.cmake
  {
    echo "cmake_minimum_required(VERSION 3.20)"
    echo "include([[$source_dir/cmake/issmpcAbi.cmake]])"
    echo "file(GLOB headers \"$1/*/issmpc/*.h\")"
    echo "issmpc_plugin_abi_fingerprint(abi \"$2\" \${headers} \"$1/core/issmpc/version.h.in\")"
    echo "message(\"\${abi}\")"
  } >"$script"
  "$cmake_cmd" -P "$script" 2>&1
}
version=$(sed -n 's/^#define ISSMPC_VERSION_STRING "\(.*\)"$/\1/p' "$prefix/include/issmpc/version.h")
headers=$work/changed-headers
cp -r "$source_dir/framework/include" "$headers"
same=$(fingerprint "$headers" "$version")
[[ "$same" == "$abi" ]] || fail "the fingerprint recomputed from framework/include is '$same', the installed one $abi"
# A new private member in the plant seam: the layout every plant plugin inherits changes.
edit='s|^  std::unique_ptr<Impl> impl_;$|  std::unique_ptr<Impl> impl_;\n  double added_by_install_plugin_test_ = 0;|'
sed -i "$edit" "$headers/data/issmpc/plant.h"
grep -q added_by_install_plugin_test_ "$headers/data/issmpc/plant.h" || fail "could not edit the copy of plant.h"
changed=$(fingerprint "$headers" "$version")
[[ "$changed" =~ ^[0-9a-f]{16}$ ]] || fail "no fingerprint for the changed headers: $changed"
[[ "$changed" != "$abi" ]] || fail "an edit of plant.h left the plugin ABI fingerprint at $abi"
echo "fingerprint $abi; with the edited plant.h $changed"
# The installation as a framework configured with the edited header would have made it.
stale_prefix=$work/prefix-changed-header
cp -a "$prefix" "$stale_prefix"
sed -i "$edit" "$stale_prefix/include/issmpc/plant.h"
sed -i "s|^#define ISSMPC_PLUGIN_ABI \"$abi\"$|#define ISSMPC_PLUGIN_ABI \"$changed\"|" "$stale_prefix/include/issmpc/version.h"
grep -qF "\"$changed\"" "$stale_prefix/include/issmpc/version.h" || fail "could not set the fingerprint of the changed installation"
stale_build=$work/hello_plant-changed-header
run "$work/stale_configure.log" "$cmake_cmd" -S "$source_dir/docs/examples/hello_plant" -B "$stale_build" \
  -DCMAKE_PREFIX_PATH="$stale_prefix" -DCMAKE_BUILD_TYPE="${build_type:-Release}" -DCMAKE_CXX_COMPILER="$cxx_compiler" \
  "${extra_flags[@]}"
run "$work/stale_build.log" "$cmake_cmd" --build "$stale_build" -j2
stale_module=$stale_build/issmpc_plugin_plant_hello_plant.so
[[ -f "$stale_module" ]] || fail "$stale_module was not built"
expect_refused stale "$stale_build" "$stale_module" "$changed"
if plugin_list "$work/stale.out" | grep -q "hello_plant"; then fail "the module built against the changed header was loaded"; fi
# A run whose scenario uses that plugin stops before it starts: exit 2, a message that names the
# refused module and why, and no run folder.
cat >"$work/stale_scenario.yaml" <<'YAML'
name: stale_plugin
seed: 1
stages: [dataset]
plant:
  name: hello_plant
dataset:
  train_experiments: 1
  validation_experiments: 1
  test_experiments: 1
  samples_per_experiment: 50
YAML
capture "$work/stale_run.out" "$work/stale_run.err" env ISSMPC_PLUGIN_PATH="$stale_build" \
  "$issmpc" run "$work/stale_scenario.yaml" --results "$work/stale_results"
[[ $status -eq 2 ]] || fail "issmpc run with the refused hello_plant exited with $status, not 2: $(cat "$work/stale_run.err")"
grep -qF "unknown plant plugin 'hello_plant'" "$work/stale_run.err" ||
  fail "the run's error does not say the plant is unknown: $(cat "$work/stale_run.err")"
grep -qF "refused: plugin module $stale_module" "$work/stale_run.err" ||
  fail "the run's error does not name the refused module: $(cat "$work/stale_run.err")"
grep -q "rebuild the module against this framework" "$work/stale_run.err" ||
  fail "the run's error does not say why the module was refused: $(cat "$work/stale_run.err")"
[[ ! -e "$work/stale_results/stale_plugin" ]] || fail "the refused run left a run folder: $(ls -R "$work/stale_results")"
echo "issmpc run with the refused module: exit 2: $(grep -o "unknown plant plugin 'hello_plant'[^;]*" "$work/stale_run.err")"

step "7. the installed issmpc reports what it searched: a wrong path entry warns, each module is listed"
# ISSMPC_PLUGIN_PATH: the example's folder, the module file itself (a mistake: a warning) and the
# folder of the module of another fingerprint (refused, listed with its version and fingerprint).
capture "$work/report.out" "$work/report.err" env ISSMPC_PLUGIN_PATH="$example_build:$module:$wrong/build/plugins" \
  "$issmpc" plugins
[[ $status -eq 0 ]] || fail "issmpc plugins with a wrong path entry exited with $status: $(cat "$work/report.err")"
grep -qF "issmpc: warning: plugin folder '$module' (ISSMPC_PLUGIN_PATH) is a file, not a folder" "$work/report.err" ||
  fail "no warning for the module file on ISSMPC_PLUGIN_PATH: $(cat "$work/report.err")"
grep -qF "  loaded  $module  issmpc $version, ABI $abi" "$work/report.out" ||
  fail "hello_plant's module is not listed as loaded with version $version and ABI $abi: $(cat "$work/report.out")"
grep -qF "  refused $wrong_module  issmpc 99.0.0, ABI 0123456789abcdef" "$work/report.out" ||
  fail "the module of another fingerprint is not listed as refused: $(cat "$work/report.out")"

step "8. docs/examples/projected_gradient_solver passes issmpc conformance; its wrong variants fail it"
# build_solver <tag> <defect>: the example built against the install into $work/<tag>, with
# PROJECTED_GRADIENT_DEFECT=<defect> (empty: the correct solver).
build_solver() {
  local tag=$1 defect=$2
  run "$work/${tag}_configure.log" "$cmake_cmd" -S "$source_dir/docs/examples/projected_gradient_solver" \
    -B "$work/$tag" -DCMAKE_PREFIX_PATH="$prefix" -DCMAKE_BUILD_TYPE="${build_type:-Release}" \
    -DCMAKE_CXX_COMPILER="$cxx_compiler" -DPROJECTED_GRADIENT_DEFECT="$defect" "${extra_flags[@]}"
  run "$work/${tag}_build.log" "$cmake_cmd" --build "$work/$tag" -j2
  [[ -f "$work/$tag/issmpc_plugin_mpc_solver_projected_gradient.so" ]] || fail "the $tag solver module was not built"
}
build_solver pg ""
capture "$work/pg.out" "$work/pg.err" env ISSMPC_PLUGIN_PATH="$work/pg" "$issmpc" conformance mpc_solver projected_gradient
cat "$work/pg.out"
[[ $status -eq 0 ]] || fail "issmpc conformance mpc_solver projected_gradient exited with $status: $(cat "$work/pg.err")"
grep -q "checks passed, 0 failed" "$work/pg.out" || fail "no summary line with 0 failed"
grep -q "passed .* convex_interior_optimum" "$work/pg.out" || fail "the table does not list convex_interior_optimum as passed"
# --json and --only: one check, as JSON.
capture "$work/pg.json" "$work/pg_json.err" env ISSMPC_PLUGIN_PATH="$work/pg" "$issmpc" conformance mpc_solver \
  projected_gradient --only rosenbrock_active_bound --json
[[ $status -eq 0 ]] || fail "issmpc conformance --json exited with $status: $(cat "$work/pg_json.err")"
json_check "$work/pg.json" "
string(JSON n LENGTH \"\${json}\" checks)
string(JSON name GET \"\${json}\" checks 0 name)
string(JSON st GET \"\${json}\" checks 0 status)
string(JSON failed GET \"\${json}\" failed)
if(NOT n EQUAL 1 OR NOT name STREQUAL rosenbrock_active_bound OR NOT st STREQUAL passed OR NOT failed EQUAL 0)
  message(FATAL_ERROR \"expected one passed check rosenbrock_active_bound, got \${json}\")
endif()"
# Bad input is exit 2 with a message: an option outside its range, an unknown option, an unknown plugin.
for bad in "--set memory=0:memory" "--set memry=3:allowed: armijo_sigma, memory, max_backtracks" \
           "--only no_such_check:checks:"; do
  args=${bad%%:*}
  expect=${bad#*:}
  # shellcheck disable=SC2086 # the option and its value are two words
  capture /dev/null "$work/pg_bad.err" env ISSMPC_PLUGIN_PATH="$work/pg" "$issmpc" conformance mpc_solver \
    projected_gradient $args
  [[ $status -eq 2 ]] || fail "$args: expected exit status 2, got $status"
  grep -qF "$expect" "$work/pg_bad.err" || fail "$args: the message does not say '$expect': $(cat "$work/pg_bad.err")"
done
capture /dev/null "$work/pg_unknown.err" "$issmpc" conformance mpc_solver projected_gradient
[[ $status -eq 2 ]] || fail "without the plugin path: expected exit status 2, got $status"
grep -q "unknown mpc_solver plugin 'projected_gradient'" "$work/pg_unknown.err" || fail "no unknown-plugin message: $(cat "$work/pg_unknown.err")"
# expect_failed <tag> <check...>: the wrong variant built into $work/<tag> fails (exit 1) the named checks;
# it is found through --plugin-path this time.
expect_failed() {
  local tag=$1
  shift
  capture "$work/$tag.out" "$work/$tag.err" "$issmpc" conformance mpc_solver projected_gradient --plugin-path "$work/$tag"
  cat "$work/$tag.out"
  [[ $status -eq 1 ]] || fail "$tag: expected exit status 1, got $status: $(cat "$work/$tag.err")"
  for check in "$@"; do
    grep -qE "FAILED .* $check( |\$)" "$work/$tag.out" || fail "$tag: the check $check is not reported FAILED"
  done
}
build_solver pg_solved_early solved_early
expect_failed pg_solved_early convex_interior_optimum rosenbrock_interior_optimum fixture_mpc_set_point_needing_saturation
build_solver pg_out_of_bounds out_of_bounds
expect_failed pg_out_of_bounds convex_active_bounds_separable_is_projection mpc_shaped_saturated
grep -q "violates upper bound" "$work/pg_out_of_bounds.out" || fail "the out-of-bounds failure does not say which bound"

step "9. docs/examples/hello_model passes issmpc conformance model; its wrong variant fails it; certify reads its files"
build_model() {
  local tag=$1 defect=$2
  run "$work/${tag}_configure.log" "$cmake_cmd" -S "$source_dir/docs/examples/hello_model" \
    -B "$work/$tag" -DCMAKE_PREFIX_PATH="$prefix" -DCMAKE_BUILD_TYPE="${build_type:-Release}" \
    -DCMAKE_CXX_COMPILER="$cxx_compiler" -DTANH_RNN_DEFECT="$defect" "${extra_flags[@]}"
  run "$work/${tag}_build.log" "$cmake_cmd" --build "$work/$tag" -j2
  [[ -f "$work/$tag/issmpc_plugin_model_tanh_rnn.so" ]] || fail "the $tag model module was not built"
}
build_model hm ""
capture "$work/hm.out" "$work/hm.err" env ISSMPC_PLUGIN_PATH="$work/hm" "$issmpc" conformance model tanh_rnn
cat "$work/hm.out"
[[ $status -eq 0 ]] || fail "issmpc conformance model tanh_rnn exited with $status: $(cat "$work/hm.err")"
grep -q "8 of 8 checks passed, 0 failed" "$work/hm.out" || fail "tanh_rnn: not every model check passed"
build_model hm_wrong gradient
capture "$work/hm_wrong.out" "$work/hm_wrong.err" "$issmpc" conformance model tanh_rnn --plugin-path "$work/hm_wrong"
cat "$work/hm_wrong.out"
[[ $status -eq 1 ]] || fail "hm_wrong: expected exit status 1, got $status: $(cat "$work/hm_wrong.err")"
grep -qE "FAILED .* sequence_gradient_matches_finite_differences( |\$)" "$work/hm_wrong.out" ||
  fail "hm_wrong: the gradient check is not reported FAILED"
# A model file of the out-of-tree class: ||A||_inf = 0.5 + 0.2 = 0.7, so the residual is -0.3 (δISS).
cat > "$work/tanh_rnn.json" <<'JSON'
{"format": "issmpc-model", "version": 1, "class": "tanh_rnn", "layers": [2], "nu": 1, "ny": 1,
 "weights": {"A": [[0.5, -0.2], [0.1, 0.3]], "B": [[1.0], [-0.5]], "b": [0.0, 0.1], "C": [[1.0, 0.5]], "b_y": [0.0]},
 "normalization": {"u_min": [0], "u_max": [1], "y_min": [0], "y_max": [1]}}
JSON
capture "$work/hm_certify.out" "$work/hm_certify.err" env ISSMPC_PLUGIN_PATH="$work/hm" "$issmpc" certify "$work/tanh_rnn.json"
cat "$work/hm_certify.out"
[[ $status -eq 0 ]] || fail "issmpc certify of a tanh_rnn file exited with $status: $(cat "$work/hm_certify.err")"
grep -q "norm_A_inf_minus_1" "$work/hm_certify.out" || fail "certify does not name the class's residual"
grep -qE "(-0\.3|-0\.29999)" "$work/hm_certify.out" || fail "certify does not print the residual -0.3"

echo "install_plugin_test: all checks passed"
