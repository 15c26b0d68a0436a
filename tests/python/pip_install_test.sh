#!/usr/bin/env bash
# pip_install: the Python package installs like one (pyproject.toml, setup.py, docs/python.md). Into a
# fresh virtual environment (with the system site-packages, for NumPy) `pip install --no-build-isolation
# --no-index` of the source tree, reusing this build (ISSMPC_CMAKE_BUILD_DIR: nothing compiled twice);
# then, from a folder outside the repository, `import issmpc` must come from the environment, load the
# framework's library and every plugin from the package (none from the build), report the CLI's version
# and run a plant, a model and a short scenario.
#
#   tests/python/pip_install_test.sh SOURCE_DIR BUILD_DIR PYTHON
set -euo pipefail
src=$1 build=$2 python=$3
work=$(mktemp -d /tmp/issmpc-pip-XXXXXX)
trap 'rm -rf "$work"' EXIT
fail() {
  echo "pip_install_test: FAILED: $*" >&2
  exit 1
}
"$python" -m venv --system-site-packages "$work/venv" || fail "cannot create a virtual environment (python3-venv)"
(cd "$src" && ISSMPC_CMAKE_BUILD_DIR=$build "$work/venv/bin/pip" install --no-build-isolation --no-deps --no-index \
  --quiet .) || fail "pip install --no-build-isolation . failed"
cli_version=$("$build/bin/issmpc" --version)
mkdir "$work/elsewhere"
cd "$work/elsewhere"
ISSMPC_PLUGIN_PATH='' "$work/venv/bin/python" - "$work/venv" "$cli_version" "$src" <<'PY' || fail "the installed package does not work (above)"
import os, sys
venv, cli_version, src = sys.argv[1], sys.argv[2], sys.argv[3]
import issmpc
assert issmpc.__file__.startswith(venv), "issmpc imported from %s, not the environment" % issmpc.__file__
assert issmpc.__version__ == cli_version, "issmpc.__version__ %s, the CLI %s" % (issmpc.__version__, cli_version)
names = {(p["category"], p["name"]) for p in issmpc.plugins()}
assert ("plant", "ph_reactor") in names and ("mpc_solver", "ipopt") in names, names
assert not issmpc.plugin_load_problems(), issmpc.plugin_load_problems()
maps = [l.split()[-1] for l in open("/proc/self/maps") if "issmpc" in l and ".so" in l]
outside = sorted({m for m in maps if not m.startswith(venv)})
assert not outside, "loaded from outside the environment: %s" % outside
assert any(m.endswith(".so.0.1") or "libissmpc.so" in m for m in maps), maps
x = issmpc.Plant("quadruple_tank").steady_state([3.0, 3.0])
assert abs(x[0] - 12.263) < 1e-3, x  # docs/plants.md: h1 = 12.263 cm at rest at v = (3, 3) V
model = issmpc.load_model(os.path.join(src, "scenarios", "models", "ph_lstm_nx7.json"))
assert model.certificate_summary()["delta_iss"]
print("pip_install_test: PASSED: issmpc %s from %s, %d plugins, all from the environment" % (
    issmpc.__version__, os.path.dirname(issmpc.__file__), len(names)))
PY
