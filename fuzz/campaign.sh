#!/usr/bin/env bash
# A long fuzzing campaign, by hand (not CI): every target (or those named) for
# RUNS executions each (default 10,000,000), with a seed that rotates (default: today's
# date, so each day explores elsewhere; FUZZ_SEED=N to repeat one), on the corpus kept in
# fuzz/corpus/<target>/ (it grows run after run; gitignored, regenerated from the seeds by
# make_corpus.py when missing). Appends one line per target to fuzz/campaign.log:
#   date seed target executions exec/s result
# and copies nothing: a finding stays in fuzz/artifacts/<target>/ (fix it, then move the
# input to tests/data/fuzz/). Runs one target at a time on one core; `nice` it to share.
# Built without AddressSanitizer by default (SANITIZER=none, in its own target-none/): our
# crates forbid `unsafe`, the failures sought are panics, aborts, hangs (-timeout) and
# memory (-rss_limit_mb; -malloc_limit_mb needs a sanitizer's malloc hooks), and the
# executions run 3.4-5x faster (receive_path 655 -> 2,250/s, uper_roundtrip 2,819 ->
# 11,988/s here). SANITIZER=address gives cargo fuzz's default, as CI's fuzz/run.sh runs.
#
#   fuzz/campaign.sh                 # all targets, 1e7 each (hours: receive_path runs about
#                                    # 2,000 executions a second)
#   RUNS=1000000 fuzz/campaign.sh spdu_verify wsmp_dot2
set -uo pipefail
cd "$(dirname "$0")"
export RUSTC_BOOTSTRAP=1
RUNS=${RUNS:-10000000}
SEED=${FUZZ_SEED:-$(date -u +%Y%m%d)}
SANITIZER=${SANITIZER:-none}
BUILD=(-s "$SANITIZER")
[ "$SANITIZER" = address ] || BUILD+=(--target-dir "target-$SANITIZER")
# Per-target libFuzzer flags. receive_path: inputs up to 512 octets (libFuzzer's
# default grows to 4,096), since one input's cost grows with its length (each octet
# can be a flood of 64 datagrams, or up to 65 s of control ticks): 512 octets still
# reach every bound (128 floods pass MAX_PAIRS' 8,192 pairs, 16 the queue's 1,024).
declare -A FLAGS=([receive_path]="-max_len=512")
ALL=(uper_decode uper_roundtrip wsmp_dot2 link_frame obu_datagram receive_path spdu_verify ifm_datagram trust_folder)
TARGETS=("$@")
[ ${#TARGETS[@]} -eq 0 ] && TARGETS=("${ALL[@]}")
cargo fuzz build "${BUILD[@]}" || exit 1
[ -d corpus/uper_decode ] || python3 make_corpus.py || exit 1
failed=0
for t in "${TARGETS[@]}"; do
  mkdir -p "artifacts/$t" "corpus/$t"
  before=$(ls "artifacts/$t" | wc -l)
  log=$(mktemp)
  cargo fuzz run "${BUILD[@]}" "$t" "corpus/$t" -- -seed="$SEED" -runs="$RUNS" -timeout=10 \
    -rss_limit_mb=2048 -malloc_limit_mb=64 -print_final_stats=1 ${FLAGS[$t]:-} >"$log" 2>&1
  runs=$(grep -o 'stat::number_of_executed_units: *[0-9]*' "$log" | grep -o '[0-9]*$')
  rate=$(grep -o 'stat::average_exec_per_sec: *[0-9]*' "$log" | grep -o '[0-9]*$')
  if [ "$(ls "artifacts/$t" | wc -l)" -gt "$before" ]; then
    result="FINDING in artifacts/$t"; failed=1
  else
    result="clean"
  fi
  echo "$(date -u +%FT%TZ) seed=$SEED sanitizer=$SANITIZER ${FLAGS[$t]:+${FLAGS[$t]} }$t ${runs:-?} ${rate:-?}/s $result" | tee -a campaign.log
  rm -f "$log"
done
exit $failed
