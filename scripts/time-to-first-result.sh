#!/usr/bin/env bash
# Time from a fresh clone to the first result, as a new user meets it: the README's two commands,
# each in its own fresh clone with an empty target directory, one after the other.
#
#   scripts/time-to-first-result.sh [REV] [OUT]
#
# REV (default HEAD) is checked out of this repository into a new clone; OUT (default
# target/first-result/REV) receives cargo's --timings reports, the logs and `times.tsv`:
#   main  the README's first command: `cargo build --release --locked`, then
#         `./target/release/monitor run`; the seconds to the end of the build, to the run's first
#         status line, and to its end, with its exit code;
#   tests the README's second command, `cargo test --workspace --locked`, from an empty target;
#         the seconds to the end of its build (the first `Running` line) and to its end, with its
#         exit code.
# The crates are fetched once before either clock starts (`cargo fetch --locked`, timed on its own
# line): downloading is the network's time, not the build's, and is the same for both.
# The two commands are read from the README itself, so the script times what the README says.
set -euo pipefail
src=$(cd "$(dirname "$0")/.." && pwd)
rev=${1:-HEAD}
sha=$(git -C "$src" rev-parse --short "$rev")
out=${2:-$src/target/first-result/$sha}
mkdir -p "$out"
out=$(cd "$out" && pwd)
work=$(mktemp -d "${TMPDIR:-/tmp}/first-result.XXXXXX")
# Readable by others: the isolation tests run the built binaries as another user.
chmod 755 "$work"
trap 'rm -rf "$work"' EXIT
# PHASES="main tests" (the default) or either alone.
phases=${PHASES:-main tests}

now() { date +%s.%N; }
since() { awk -v a="$1" -v b="$(now)" 'BEGIN { printf "%.1f", b - a }'; }
# One line of times.tsv, also shown.
record() { printf '%s\t%s\n' "$1" "$2" | tee -a "$out/times.tsv"; }

# A fresh clone of REV in $work/NAME, its crates fetched (timed on its own line).
clone() {
  git clone -q --no-local "$src" "$work/$1"
  git -C "$work/$1" checkout -q "$sha"
  local t
  t=$(now)
  (cd "$work/$1" && cargo fetch --locked -q)
  record fetch_s "$(since "$t")"
}

# The README's two commands, from its fenced block (the lines that end in the "# the main job" and
# "# the tests" comments).
readme_command() {
  grep -E "# $1" "$work/$2/README.md" | head -1 | sed -E 's/[[:space:]]+#.*$//'
}

# stamped DIR LOG PATTERN KEY COMMAND...: runs COMMAND in DIR with its output in LOG, read line by
# line so that the first line matching PATTERN is recorded as KEY (seconds since the clock $t)
# when it arrives. Sets $rc to COMMAND's exit code.
stamped() {
  local dir=$1 log=$2 pattern=$3 key=$4
  shift 4
  set +e
  (cd "$dir" && "$@" 2>&1) | {
    local line seen=""
    while IFS= read -r line; do
      printf '%s\n' "$line" >>"$log"
      if [ -z "$seen" ] && [[ $line =~ $pattern ]]; then
        seen=1
        record "$key" "$(since "$t")"
      fi
    done
  }
  rc=${PIPESTATUS[0]}
  set -e
}

: >"$out/times.tsv"
record rev "$sha	$(git -C "$src" log -1 --format=%s "$sha" | cut -c1-80)"
record host "$(nproc) cpus, load $(cut -d' ' -f1-3 /proc/loadavg), $(date -u +%FT%TZ)"

if [[ " $phases " == *" main "* ]]; then
  clone main
  main_cmd=$(readme_command "the main job" main)
  read -r -a build_cmd <<<"${main_cmd%%&&*}"
  read -r -a run_cmd <<<"${main_cmd#*&& }"
  record main_cmd "$main_cmd"
  t=$(now)
  (cd "$work/main" && "${build_cmd[@]}" --timings >"$out/main-build.log" 2>&1)
  record main_build_s "$(since "$t")"
  cp "$work/main/target/cargo-timings/cargo-timing.html" "$out/main-build-timings.html"
  # The first status line: "monitor: 10s tick N/M | ...".
  stamped "$work/main" "$out/main-run.log" '^monitor: .* tick [0-9]+/' main_first_status_s "${run_cmd[@]}"
  record main_end_s "$(since "$t")	exit $rc"
  grep -E 'upright|fell|verdict' "$out/main-run.log" | tail -3 | sed 's/^/main_verdict	/' | tee -a "$out/times.tsv" || true
  rm -rf "$work/main"
fi

if [[ " $phases " == *" tests "* ]]; then
  clone tests
  test_cmd=$(readme_command "the tests" tests)
  read -r -a test_argv <<<"$test_cmd"
  record tests_cmd "$test_cmd"
  t=$(now)
  # The build ends at the first "Running" line.
  stamped "$work/tests" "$out/tests.log" '^[[:space:]]*Running' tests_build_s "${test_argv[@]}" --timings
  record tests_end_s "$(since "$t")	exit $rc"
  cp "$work/tests/target/cargo-timings/cargo-timing.html" "$out/tests-timings.html" 2>/dev/null || true
  grep -E '^test result:' "$out/tests.log" | awk '{p+=$4; f+=$6; i+=$8} END {print "tests_counts\t" p " passed, " f " failed, " i " ignored"}' | tee -a "$out/times.tsv"
  # The slowest test binaries, from cargo's "Running" lines and the "finished in" of each.
  awk '/Running/ {name=$2} /^test result:/ {for (i=1;i<=NF;i++) if ($i=="in") print $(i+1) "\t" name}' "$out/tests.log" \
    | sort -rn | head -8 | sed 's/^/tests_slowest	/' | tee -a "$out/times.tsv"
fi
