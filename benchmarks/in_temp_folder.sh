#!/usr/bin/env bash
# benchmarks/in_temp_folder.sh <command> [<argument> ...]: runs the command in a new, empty temporary
# folder (outside the source and build trees, removed afterwards) and exits with its status. ctest runs
# every benchmark smoke test through it: a benchmark that found its data relative to the working
# folder, or through a relative __FILE__, would pass when run from its build folder and fail under
# scripts/bench; here it fails its smoke test. The benchmarks find their data by absolute paths
# (bench_util.h: SourcePath).
set -euo pipefail
[[ $# -ge 1 ]] || {
  echo "usage: $0 <command> [<argument> ...]" >&2
  exit 2
}
dir=$(mktemp -d "${TMPDIR:-/tmp}/issmpc-bench-smoke.XXXXXX")
trap 'rm -rf "$dir"' EXIT
cd "$dir"
"$@"
