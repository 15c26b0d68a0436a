# shellcheck shell=bash disable=SC2034
# scripts/ccache.sh: sourced (not run) by scripts/setup, scripts/test and .ci/run. Every build goes
# through ccache when it is on PATH (docs/testing.md, section "ccache"):
#
#   ISSMPC_CCACHE=0           build without ccache (also takes it out of a build folder configured with it)
#   CMAKE_CXX_COMPILER_LAUNCHER=<launcher>  an explicit launcher of your own is used instead
#   CCACHE_DIR, CCACHE_BASEDIR, CCACHE_MAXSIZE, CCACHE_SLOPPINESS, CCACHE_STATSLOG  ccache's own settings: when set (in the
#                             environment or a ccache.conf) they are left alone; otherwise CCACHE_BASEDIR
#                             is the repository root (clones in other folders share the cache),
#                             CCACHE_MAXSIZE 5G and CCACHE_SLOPPINESS pch_defines,time_macros (for
#                             the precompiled headers). The cache stays where ccache keeps it (~/.cache/ccache).

# ccache_origin <key>: where ccache's setting <key> comes from: "default", "environment" or a file.
ccache_origin() {
  local conf
  conf=$(ccache -p 2>/dev/null) || true
  sed -n "s/^(\(.*\)) $1 = .*$/\1/p" <<<"$conf"
}

# ccache_value <key>: ccache's setting <key> (empty when unset).
ccache_value() {
  local conf
  conf=$(ccache -p 2>/dev/null) || true
  sed -n "s/^(.*) $1 = \(.*\)$/\1/p" <<<"$conf"
}

# ccache_env <root>: decides whether builds use ccache and exports its defaults. Sets
#   ccache_launcher  what goes to CMAKE_CXX/C_COMPILER_LAUNCHER ("" = no launcher)
#   ccache_used      1 when that launcher is ccache
#   ccache_note      one line for the log: why (not) and with which settings
ccache_env() {
  local root=$1
  ccache_launcher=
  ccache_used=0
  if [[ -n ${CMAKE_CXX_COMPILER_LAUNCHER:-} ]]; then
    ccache_launcher=$CMAKE_CXX_COMPILER_LAUNCHER
    [[ $(basename "${ccache_launcher%%;*}") == ccache ]] && ccache_used=1
    ccache_note="launcher $ccache_launcher (CMAKE_CXX_COMPILER_LAUNCHER)"
    [[ $ccache_used -eq 1 ]] || return 0
  else
    case ${ISSMPC_CCACHE:-1} in
      0 | off | OFF | no | false)
        ccache_note="off (ISSMPC_CCACHE=$ISSMPC_CCACHE)"
        return 0
        ;;
    esac
    if ! ccache_launcher=$(command -v ccache 2>/dev/null); then
      ccache_launcher=
      ccache_note="not installed (builds without it)"
      return 0
    fi
    ccache_used=1
  fi
  if [[ -z ${CCACHE_BASEDIR+set} && $(ccache_origin base_dir) == default ]]; then
    export CCACHE_BASEDIR=$root
  fi
  if [[ -z ${CCACHE_MAXSIZE+set} && $(ccache_origin max_size) == default ]]; then
    export CCACHE_MAXSIZE=5G
  fi
  # The precompiled headers (CMake option ISSMPC_PCH): ccache caches units that use one only with these
  # (its manual, "Precompiled headers"); the header is included with -include, as ccache asks.
  if [[ -z ${CCACHE_SLOPPINESS+set} && $(ccache_origin sloppiness) == default ]]; then
    export CCACHE_SLOPPINESS=pch_defines,time_macros
  fi
  local version
  version=$(ccache --version 2>/dev/null) || true
  version=${version%%$'\n'*}
  ccache_note="$ccache_launcher (${version#ccache version }): cache $(ccache_value cache_dir), max $(ccache_value max_size), base_dir $(ccache_value base_dir)"
}

# ccache_log_lines <file>: the number of lines of a stats log (0 when it does not exist).
ccache_log_lines() {
  if [[ -f $1 ]]; then wc -l <"$1"; else echo 0; fi
}

# ccache_summary <stats log> [<first line>]: hits and misses of the compilations that ccache logged
# (stats_log: one "# <source>" line per compilation, then its counters) from line <first line> + 1 on.
ccache_summary() {
  local log=$1 from=${2:-0}
  if [[ ! -s $log ]]; then
    echo "no compilation through ccache"
    return 0
  fi
  tail -n +"$((from + 1))" "$log" | awk '
    function close_entry() { if (open && !counted) other++; open = 1; counted = 0 }
    /^# / { close_entry(); next }
    $0 == "direct_cache_hit" || $0 == "preprocessed_cache_hit" { hits++; counted = 1 }
    $0 == "cache_miss" { misses++; counted = 1 }
    END {
      if (open && !counted) other++
      n = hits + misses
      if (n + other == 0) { print "no compilation through ccache"; exit }
      printf "%d hits, %d misses (hit rate %s)", hits, misses, n ? sprintf("%.0f%%", 100 * hits / n) : "n/a"
      if (other) printf ", %d not cacheable", other
      printf "\n"
    }'
}

# ccache_size: "<used> of <max>" of the cache, for the log.
ccache_size() {
  local stats kib
  stats=$(ccache --print-stats 2>/dev/null) || stats=
  kib=$(sed -n 's/^cache_size_kibibyte[[:space:]]*//p' <<<"$stats")
  if [[ -n $kib ]]; then
    awk -v k="$kib" -v m="$(ccache_value max_size)" 'BEGIN {
      if (k < 1048576) printf "%.0f MB of %s\n", k / 1024, m; else printf "%.2f GB of %s\n", k / 1048576, m }'
  else
    stats=$(ccache -s 2>/dev/null) || stats=
    sed -n '/[Cc]ache size/{s/^ *//;p;q;}' <<<"$stats"
  fi
}
