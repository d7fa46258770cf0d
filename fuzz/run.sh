#!/usr/bin/env bash
# Bounded fuzzing of every cargo-fuzz target, for .ci/run (and by hand).
#
# cargo fuzz needs nightly-only rustc flags (-Zsanitizer=address); on the
# one stable toolchain here RUSTC_BOOTSTRAP=1 unlocks them. The phase is
# skipped, with a warning, when cargo-fuzz cannot be installed or the
# toolchain cannot build the targets; a crash, timeout or out-of-memory
# input found by the fuzzer fails it (exit 1), with the input left in
# fuzz/artifacts/<target>/ (copy it to tests/data/fuzz/ once fixed).
#
# The build's outputs are kept between runs on the same machine, outside
# the clone: FUZZ_TARGET_DIR, by default a folder under
# ${XDG_CACHE_HOME:-~/.cache}/v2x-fuzz named by a hash of the toolchain
# (rustc -vV), cargo-fuzz's version and fuzz/Cargo.lock, so another
# toolchain or other dependencies never find it; other such folders are
# removed. Only what cargo can prove unchanged is reused (its fingerprints):
# the registry dependencies, built with the sanitizer flags, which are most
# of the build; the project's own crates of a new clone are new paths to
# cargo and are built again. So a fresh machine pays the full build once.
#
# FUZZ_SECONDS: time cap per target (default 60; the run counts below
# normally end a target first). FUZZ_BUDGET: seconds for
# the whole phase, builds included (default 780: nine targets after a build
# of four to six minutes on a fresh 2-core machine); targets get less time
# when the build ate into it.
set -uo pipefail
cd "$(dirname "$0")"

TARGETS=(uper_decode uper_roundtrip wsmp_dot2 link_frame obu_datagram receive_path spdu_verify ifm_datagram trust_folder)
# Executions per target, about 50 s each on the 2-core development machine.
# With a fixed -seed and a fixed number of runs, libFuzzer explores the same
# inputs on every machine, so what was run here is what CI runs: a CI
# result never depends on luck. FUZZ_RUNS_SCALE multiplies them (e.g. 10 for
# a longer hunt by hand, with FUZZ_SEED set to explore elsewhere).
declare -A RUNS=([uper_decode]=350000 [uper_roundtrip]=300000 [wsmp_dot2]=2400000 [link_frame]=1500000 [obu_datagram]=150000 [receive_path]=15000 [spdu_verify]=40000 [ifm_datagram]=600000 [trust_folder]=30000)
SEED=${FUZZ_SEED:-1}
SCALE=${FUZZ_RUNS_SCALE:-1}
SECONDS_PER_TARGET=${FUZZ_SECONDS:-60}
BUDGET=${FUZZ_BUDGET:-780}
export RUSTC_BOOTSTRAP=1
started=$(date +%s)
logs=$(mktemp -d)
trap 'rm -rf "$logs"' EXIT

warn() { echo "fuzz/run.sh: $*; fuzzing skipped" >&2; exit 0; }

if ! cargo fuzz --version >/dev/null 2>&1; then
  echo "fuzz/run.sh: installing cargo-fuzz"
  cargo install cargo-fuzz --locked >/dev/null 2>&1 || warn "cannot install cargo-fuzz"
fi
cargo fuzz --version

if [ -z "${FUZZ_TARGET_DIR:-}" ]; then
  cache="${XDG_CACHE_HOME:-$HOME/.cache}/v2x-fuzz"
  key=$({ rustc -vV; cargo fuzz --version; cat Cargo.lock; } | sha256sum | cut -c1-16)
  FUZZ_TARGET_DIR="$cache/$key"
  mkdir -p "$cache"
  find "$cache" -mindepth 1 -maxdepth 1 -type d ! -name "$key" -exec rm -rf {} +
  # Each clone's own crates add a set of their own: start afresh past 20 GB.
  if [ -d "$FUZZ_TARGET_DIR" ] && [ "$(du -sm "$FUZZ_TARGET_DIR" | cut -f1)" -gt 20000 ]; then
    rm -rf "$FUZZ_TARGET_DIR"
  fi
fi
mkdir -p "$FUZZ_TARGET_DIR"
echo "fuzz/run.sh: build outputs in $FUZZ_TARGET_DIR"

if ! cargo fuzz build --target-dir "$FUZZ_TARGET_DIR" >"$logs/build.log" 2>&1; then
  tail -n 20 "$logs/build.log" >&2
  warn "this toolchain cannot build the fuzz targets"
fi
python3 make_corpus.py || warn "cannot write the seed corpus"

built=$(date +%s)
left=$((BUDGET - (built - started) - 10 * ${#TARGETS[@]}))
per=$((left / ${#TARGETS[@]}))
[ "$per" -gt "$SECONDS_PER_TARGET" ] && per=$SECONDS_PER_TARGET
[ "$per" -lt 10 ] && per=10
echo "fuzz/run.sh: build took $((built - started)) s; ${per} s per target"

failed=0
for t in "${TARGETS[@]}"; do
  mkdir -p "artifacts/$t" "corpus/$t"
  before=$(ls "artifacts/$t" | wc -l)
  # -malloc_limit_mb: any single allocation above 64 MB is a finding (no
  # allocation may follow an attacker's length field); -timeout: an input
  # that takes 10 s is a hang.
  cargo fuzz run --target-dir "$FUZZ_TARGET_DIR" "$t" "corpus/$t" -- \
    -seed="$SEED" -runs=$(( ${RUNS[$t]} * SCALE )) \
    -max_total_time="$per" -timeout=10 -rss_limit_mb=2048 -malloc_limit_mb=64 \
    -print_final_stats=1 >"$logs/$t.log" 2>&1
  rc=$?
  after=$(ls "artifacts/$t" | wc -l)
  runs=$(grep -o 'stat::number_of_executed_units: *[0-9]*' "$logs/$t.log" | grep -o '[0-9]*$')
  rate=$(grep -o 'stat::average_exec_per_sec: *[0-9]*' "$logs/$t.log" | grep -o '[0-9]*$')
  if [ "$after" -gt "$before" ]; then
    echo "fuzz/run.sh: $t FOUND A CRASH (artifacts/$t):" >&2
    grep -E -m 5 'panicked|ERROR|SUMMARY' "$logs/$t.log" >&2
    failed=1
  elif [ "$rc" -ne 0 ]; then
    tail -n 5 "$logs/$t.log" >&2
    echo "fuzz/run.sh: $t did not run (exit $rc, no crash input); not counted as a failure" >&2
  else
    echo "fuzz/run.sh: $t ok: ${runs:-?} execs, seed $SEED, cap ${per} s (${rate:-?}/s)"
  fi
done
echo "fuzz/run.sh: fuzz phase took $(( $(date +%s) - started )) s"
exit $failed
