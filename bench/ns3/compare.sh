#!/usr/bin/env bash
# The channel model against ns-3 (BENCHMARKS.md, "Channel model against ns-3"; issue 17):
# PDR per distance of one transmitter-receiver pair with 0, 100 and 300 contenders
# broadcasting 100-octet WSMs at 10 Hz within 823.1 m of the transmitter (the default
# `--contender-radius-m` of `v2x link characterize`, decode_range_m of the [link]
# defaults), from
#   ours   v2x link characterize --set 'link.model="channel"' --contenders N --json
#   ns-3   bench/ns3/dsrc_pdr.cc (ns-3.37, 802.11p OCB, YansWifiPhy, the same link budget)
# for the same simulated time, and the wall time each takes per simulated second.
#
#   bench/ns3/compare.sh [DURATION_S] [SEED]    (defaults: 10 s, seed 1)
#
# Environment: DISTANCES (default 50,100,200,...,900), CONTENDERS (default "0 100 300"),
# OUT (default bench/ns3/results), OURS_SET (extra --set for ours, space separated),
# NS3_ARGS (extra arguments for dsrc_pdr, e.g. --frameCapture=1), TAG (suffix of the
# result files, default none; NS3_TAG that of the ns-3 files, default TAG), REUSE_NS3=1 (keep an ns-3 result file already there: for
# runs that change only ours).
#
# Manual benchmark: not part of `cargo test` or CI. Installs ns3 and libns3-dev (Debian's
# ns-3.37) with apt-get when they are missing, and matplotlib with pip for the plot.
set -euo pipefail
cd "$(dirname "$0")/../.."
DURATION=${1:-10}
SEED=${2:-1}
DISTANCES=${DISTANCES:-50,100,200,300,400,500,600,700,800,900}
CONTENDERS=${CONTENDERS:-0 100 300}
OUT=${OUT:-bench/ns3/results}
TAG=${TAG:-}
NS3_TAG=${NS3_TAG-$TAG}
RADIUS=823.1
OCTETS=100

if ! pkg-config --exists ns3-wave 2>/dev/null; then
  SUDO=$([ "$(id -u)" = 0 ] || echo sudo)
  $SUDO apt-get install -y ns3 libns3-dev >&2
fi
python3 -c 'import matplotlib' 2>/dev/null || python3 -m pip install --quiet matplotlib >&2

TARGET=$(cargo metadata --format-version 1 --no-deps | python3 -c 'import json,sys; print(json.load(sys.stdin)["target_directory"])')
make -s -C bench/ns3 OUT="$TARGET/ns3" >&2
cargo build --release --quiet --bin v2x
V2X=$TARGET/release/v2x
NS3=$TARGET/ns3/dsrc_pdr
mkdir -p "$OUT"

PACKETS=$(python3 -c "print(round($DURATION * 10))")
SETS=(--set 'link.model="channel"')
for s in ${OURS_SET:-}; do SETS+=(--set "$s"); done

now() { python3 -c 'import time; print(time.monotonic())'; }
for n in $CONTENDERS; do
  echo "contenders $n: ours" >&2
  t0=$(now)
  "$V2X" link characterize "${SETS[@]}" --seed "$SEED" --distances "$DISTANCES" \
    --packets "$PACKETS" --contenders "$n" --contender-radius-m "$RADIUS" \
    --octets "$OCTETS" --json >"$OUT/ours-$n$TAG.json"
  t1=$(now)
  python3 - "$OUT/ours-$n$TAG.json" "$t0" "$t1" "$DURATION" "$SEED" "${OURS_SET:-}" <<'EOF'
import json, sys
path, t0, t1, duration, seed, sets = sys.argv[1:]
rows = json.load(open(path))
json.dump({"wall_s": float(t1) - float(t0), "duration_s": float(duration), "seed": int(seed),
           "sets": sets, "runs": len(rows), "rows": rows}, open(path, "w"), indent=1)
EOF
  if [ -n "${REUSE_NS3:-}" ] && [ -s "$OUT/ns3-$n$NS3_TAG.json" ]; then continue; fi
  echo "contenders $n: ns-3" >&2
  # shellcheck disable=SC2086
  "$NS3" --contenders="$n" --radius="$RADIUS" --duration="$DURATION" --octets="$OCTETS" \
    --distances="$DISTANCES" --seed="$SEED" ${NS3_ARGS:-} >"$OUT/ns3-$n$NS3_TAG.json"
done

python3 bench/ns3/report.py "$OUT" "$TAG" "$NS3_TAG" $CONTENDERS
