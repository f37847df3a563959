#!/usr/bin/env bash
# Time from a fresh clone to the first result, as a new user meets it: the README's two commands,
# each in its own fresh clone with an empty target directory, one after the other.
#
#   scripts/time-to-first-result.sh [REV] [OUT]
#
# REV (default HEAD) is checked out of this repository into a new clone; OUT (default
# target/first-result/REV) receives cargo's --timings reports, the logs and `times.tsv`:
#   main  the README's first command: `cargo build --release --workspace --locked`, then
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
first=""
since() { awk -v a="$1" -v b="$(now)" 'BEGIN { printf "%.1f", b - a }'; }

clone() {
  git clone -q --no-local "$src" "$work/$1"
  git -C "$work/$1" checkout -q "$sha"
}

# The README's two commands, from its fenced block (the lines that end in the "# the main job" and
# "# the tests" comments).
readme_command() {
  grep -E "# $1" "$work/$2/README.md" | head -1 | sed -E 's/[[:space:]]+#.*$//'
}

echo "rev	$sha	$(git -C "$src" log -1 --format=%s "$sha" | cut -c1-80)" | tee "$out/times.tsv"
echo "host	$(nproc) cpus, load $(cut -d' ' -f1-3 /proc/loadavg), $(date -u +%FT%TZ)" | tee -a "$out/times.tsv"

if [[ " $phases " == *" main "* ]]; then
clone main
t=$(now)
(cd "$work/main" && cargo fetch --locked -q)
echo "fetch_s	$(since "$t")" | tee -a "$out/times.tsv"

main_cmd=$(readme_command "the main job" main)
build_cmd=${main_cmd%%&&*}
run_cmd=${main_cmd#*&& }
echo "main_cmd	$main_cmd" | tee -a "$out/times.tsv"
t=$(now)
(cd "$work/main" && $build_cmd --timings >"$out/main-build.log" 2>&1)
echo "main_build_s	$(since "$t")" | tee -a "$out/times.tsv"
cp "$work/main/target/cargo-timings/cargo-timing.html" "$out/main-build-timings.html"
# The run: its stderr is read line by line so the first status line ("monitor: 1s tick N/M | ...")
# is stamped when it arrives.
first=""
set +e
(cd "$work/main" && $run_cmd 2>&1) | while IFS= read -r line; do
  printf '%s\n' "$line" >>"$out/main-run.log"
  if [ -z "$first" ] && [[ $line =~ ^monitor:\ .*\ tick\ [0-9]+/ ]]; then
    first=1
    echo "main_first_status_s	$(since "$t")" | tee -a "$out/times.tsv"
  fi
done
rc=${PIPESTATUS[0]}
set -e
echo "main_end_s	$(since "$t")	exit $rc" | tee -a "$out/times.tsv"
grep -E 'upright|fell|verdict' "$out/main-run.log" | tail -3 | sed 's/^/main_verdict	/' | tee -a "$out/times.tsv" || true
rm -rf "$work/main"
fi

if [[ " $phases " == *" tests "* ]]; then
clone tests
t=$(now)
(cd "$work/tests" && cargo fetch --locked -q)
echo "fetch_s	$(since "$t")" | tee -a "$out/times.tsv"
test_cmd=$(readme_command "the tests" tests)
echo "tests_cmd	$test_cmd" | tee -a "$out/times.tsv"
t=$(now)
set +e
(cd "$work/tests" && $test_cmd --timings 2>&1) | while IFS= read -r line; do
  printf '%s\n' "$line" >>"$out/tests.log"
  if [ -z "$first" ] && [[ $line =~ ^[[:space:]]*Running ]]; then
    first=1
    echo "tests_build_s	$(since "$t")" | tee -a "$out/times.tsv"
  fi
done
rc=${PIPESTATUS[0]}
set -e
echo "tests_end_s	$(since "$t")	exit $rc" | tee -a "$out/times.tsv"
cp "$work/tests/target/cargo-timings/cargo-timing.html" "$out/tests-timings.html" 2>/dev/null || true
grep -E '^test result:' "$out/tests.log" | awk '{p+=$4; f+=$6; i+=$8} END {print "tests_counts\t" p " passed, " f " failed, " i " ignored"}' | tee -a "$out/times.tsv"
# The slowest test binaries, from cargo's "Running" lines and the "finished in" of each.
awk '/Running/ {name=$2} /^test result:/ {for (i=1;i<=NF;i++) if ($i=="in") print $(i+1) "\t" name}' "$out/tests.log" \
  | sort -rn | head -8 | sed 's/^/tests_slowest	/' | tee -a "$out/times.tsv"
fi
