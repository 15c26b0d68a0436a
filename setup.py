"""Builds the Python package issmpc with CMake (pyproject.toml: `pip install --no-build-isolation .`).

The C++ module _issmpc, the framework's library and the plugins are built by the project's CMake build
and laid out inside the package as `cmake --install` lays them out:

    issmpc/__init__.py, torch_models.py      (python/issmpc/)
    issmpc/_issmpc.<abi>.so                  (rpath $ORIGIN/lib)
    issmpc/lib/libissmpc*.so*                (the framework and the model classes' libraries)
    issmpc/lib/issmpc/plugins/*.so           (rpath $ORIGIN/../..; the module loads this folder)

Environment:
    ISSMPC_CMAKE_BUILD_DIR   an existing, configured build folder to build in and install from (e.g. the
                             build of scripts/setup, so nothing is compiled twice); default build-pip/
                             in the source tree, configured here (Release, ccache when present)
    ISSMPC_BUILD_JOBS        parallel build jobs (default: the number of cores)
"""
import os
import re
import shutil
import subprocess
import sys
import tempfile

from setuptools import setup
from setuptools.command.build_py import build_py
from setuptools.dist import Distribution

SOURCE = os.path.dirname(os.path.abspath(__file__))
os.makedirs(os.path.join(SOURCE, "build-pip"), exist_ok=True)  # egg_base below must exist


def version():
    text = open(os.path.join(SOURCE, "CMakeLists.txt")).read()
    m = re.search(r"project\(issmpc VERSION ([0-9.]+)", text)
    if not m:
        sys.exit("setup.py: no 'project(issmpc VERSION x.y.z)' in CMakeLists.txt")
    return m.group(1)


# ccache (when the build uses it) shares objects with the other builds of this tree only with paths
# relative to it, as scripts/setup does (scripts/ccache.sh).
os.environ.setdefault("CCACHE_BASEDIR", SOURCE)


def run(cmd):
    print("setup.py: " + " ".join(cmd), flush=True)
    subprocess.run(cmd, check=True)


def cmake_build_dir():
    build = os.environ.get("ISSMPC_CMAKE_BUILD_DIR", "")
    if build:
        if not os.path.exists(os.path.join(build, "CMakeCache.txt")):
            sys.exit("setup.py: ISSMPC_CMAKE_BUILD_DIR=%s is not a configured CMake build folder" % build)
        return os.path.abspath(build)
    build = os.path.join(SOURCE, "build-pip")
    if not os.path.exists(os.path.join(build, "CMakeCache.txt")):
        cmd = ["cmake", "-S", SOURCE, "-B", build, "-DCMAKE_BUILD_TYPE=Release", "-DISSMPC_BUILD_TESTS=OFF",
               "-DISSMPC_BUILD_BENCHMARKS=OFF", "-DPython3_EXECUTABLE=" + sys.executable]
        if shutil.which("ccache"):
            cmd += ["-DCMAKE_CXX_COMPILER_LAUNCHER=ccache", "-DCMAKE_C_COMPILER_LAUNCHER=ccache"]
        run(cmd)
    return build


class BuildWithCMake(build_py):
    """build_py, then the C++ module, the library and the plugins into the package folder."""

    def run(self):
        super().run()
        build = cmake_build_dir()
        jobs = os.environ.get("ISSMPC_BUILD_JOBS", str(os.cpu_count() or 2))
        # The module (with the plugins it depends on) and the CLI: `cmake --install` installs it too.
        run(["cmake", "--build", build, "--target", "issmpc_python", "issmpc_cli", "-j", jobs])
        package = os.path.join(self.build_lib, "issmpc")
        with tempfile.TemporaryDirectory() as stage:
            run(["cmake", "--install", build, "--prefix", stage])
            lib = os.path.join(stage, "lib")
            target = os.path.join(package, "lib")
            shutil.rmtree(target, ignore_errors=True)
            os.makedirs(os.path.join(target, "issmpc"))
            for name in os.listdir(lib):
                if name.startswith("libissmpc"):
                    shutil.copy2(os.path.join(lib, name), target, follow_symlinks=False)
            shutil.copytree(os.path.join(lib, "issmpc", "plugins"), os.path.join(target, "issmpc", "plugins"))
        module_dir = os.path.join(build, "python", "issmpc")
        modules = [n for n in os.listdir(module_dir) if n.startswith("_issmpc") and n.endswith(".so")]
        if not modules:
            sys.exit("setup.py: the build made no _issmpc module in %s (python3-dev and pybind11-dev missing? "
                     "see the CMake output above)" % module_dir)
        for n in modules:
            shutil.copy2(os.path.join(module_dir, n), package)


class BinaryDistribution(Distribution):
    """A platform wheel: the package carries compiled code."""

    def has_ext_modules(self):
        return True


setup(
    version=version(),
    packages=["issmpc"],
    package_dir={"issmpc": "python/issmpc"},
    cmdclass={"build_py": BuildWithCMake},
    distclass=BinaryDistribution,
    # Keep setuptools' own folders out of build/ (the CMake build of scripts/setup).
    options={"build": {"build_base": "build-pip/setuptools"}, "egg_info": {"egg_base": "build-pip"}},
    zip_safe=False,
)
