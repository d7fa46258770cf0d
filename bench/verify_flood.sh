#!/usr/bin/env bash
# The verification flood against the three processes (BENCHMARKS.md, "Verification flood"):
# rsu-emulator --role rsu, rsu-emulator --role uav and obu-agent on scenarios/quick.toml,
# signed, at --time-scale 10, with the `flood` example sending made_up_cert and
# bad_signature SPDUs (each costs a verification before refusal) at RATE datagrams a wall
# second (default 36,000: the audit's 18,000 of each kind), against the receiver before the
# receive queue (security.receiver = "fifo") and with it ("fair"), each also without the
# flood. Prints one line per run: genuine frames (RSU + UAV) accepted at the car, DSH's
# activation and speed at the BOQ, the agent's control-tick lateness p99 and max, and its
# peak resident memory.
#
#   bench/verify_flood.sh [RATE]
#
# Manual benchmark: not part of `cargo test` or CI. Runs inside a private network namespace
# (unshare -rn), so its multicast never leaves the machine.
set -euo pipefail
cd "$(dirname "$0")/.."
if [ "${VERIFY_FLOOD_NETNS:-}" != 1 ]; then
  cargo build --release --quiet -p v2x-emulators --bin rsu-emulator --bin obu-agent
  cargo build --release --quiet -p v2x-io --example flood
  exec unshare -rn env VERIFY_FLOOD_NETNS=1 bash "$0" "$@"
fi
ip link set lo up
RATE=${1:-36000}
SCALE=10
TARGET=$(cargo metadata --format-version 1 --no-deps | python3 -c 'import json,sys; print(json.load(sys.stdin)["target_directory"])')/release
TMP=$(mktemp -d)
trap 'rm -rf "$TMP"' EXIT

run() { # receiver flood(0|1)
  local receiver=$1 flood=$2 dir="$TMP/$1-$2"
  mkdir -p "$dir"
  local start=$(( $(date +%s%3N) + 1500 ))
  local common=(--scenario scenarios/quick.toml --insecure-seeded-keys
    --set "security.receiver=\"$receiver\"" --time-scale "$SCALE" --start-at "$start")
  "$TARGET/rsu-emulator" --role rsu "${common[@]}" --out "$dir/rsu" >"$dir/rsu.out" 2>"$dir/rsu.log" &
  local rsu=$!
  "$TARGET/rsu-emulator" --role uav "${common[@]}" --out "$dir/uav" >"$dir/uav.out" 2>"$dir/uav.log" &
  local uav=$!
  "$TARGET/obu-agent" "${common[@]}" --out "$dir/obu" >"$dir/obu.out" 2>"$dir/obu.log" &
  local obu=$!
  local flood_pid=
  if [ "$flood" = 1 ]; then
    nice -n 19 "$TARGET/examples/flood" --kinds made_up_cert,bad_signature --rate "$RATE" \
      --duration-s 12 --start-at "$start" --time-scale "$SCALE" >"$dir/flood.out" 2>"$dir/flood.log" &
    flood_pid=$!
  fi
  wait "$obu" || true
  kill "$rsu" "$uav" 2>/dev/null || true
  wait "$rsu" "$uav" 2>/dev/null || true
  # The flood runs its 12 s (the run's 11 s and the start) and prints what it sent.
  [ -n "$flood_pid" ] && { wait "$flood_pid" 2>/dev/null || true; }
  python3 - "$dir" "$receiver" "$flood" <<'EOF'
import json, sys
d, receiver, flood = sys.argv[1:]
m = json.load(open(f"{d}/obu/metrics.json"))
s = m["messages"]["senders"]
genuine = sum(s.get(k, {}).get("accepted", 0) for k in ("1", "2"))
def sent_in(x):
    if isinstance(x, dict):
        return sum(v if k in ("queue_warnings_sent", "tims_sent") and isinstance(v, int) else sent_in(v) for k, v in x.items())
    if isinstance(x, list):
        return sum(sent_in(v) for v in x)
    return 0
sent = 0
for role in ("rsu", "uav"):
    try:
        sent += sent_in(json.load(open(f"{d}/{role}/sender.json")))
    except (OSError, ValueError):
        pass
rt = m.get("runtime", {})
flooded = sum(v.get("received", 0) for k, v in s.items() if int(k) >= 9000)
flood_rate = None
try:
    for line in open(f"{d}/flood.out"):
        if line.startswith("rate_per_s="):
            flood_rate = float(line.split("=")[1])
except OSError:
    pass
print(json.dumps({
    "receiver": receiver, "flood": flood == "1", "flood_sent_per_s": flood_rate,
    "flood_frames_at_car": flooded,
    "genuine_accepted": genuine, "genuine_sent": sent,
    "activation_distance_m": m.get("activation_distance_m"),
    "speed_at_boq_mps": m.get("speed_at_boq_mps"),
    "tick_p99_ms": rt.get("tick_lateness_ms_p99"), "tick_max_ms": rt.get("tick_lateness_ms_max"),
    "peak_rss_mib": round(rt.get("peak_rss_kib", 0) / 1024, 1),
    "verify_queue": m["messages"].get("verify_queue"),
}))
EOF
}

for receiver in fifo fair; do
  run "$receiver" 0
  run "$receiver" 1
done
