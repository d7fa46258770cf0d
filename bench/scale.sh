#!/usr/bin/env bash
# Simulation speed and scale of `v2x run` (BENCHMARKS.md, "Simulation speed and scale"):
# scenario seconds per wall second, link deliveries per wall second and peak RSS, for
# scenarios/mil.toml and for scenarios/scale.toml with 1, 10, 100 and 1000 background
# cars (10 Hz BSMs each, within radio range of the RSU), then with cars that receive nothing
# (traffic.receive = "none": 100, 1000 and 10,000 along 100 km, on unit-disk and on the
# channel model, issue 17); each case signed (the default,
# IEEE 1609.2) and unsecured, so the last table gives what signing and verifying cost:
# the extra CPU over the SPDUs signed (frames sent) and verified (by the RSU and the
# ego's agent; the background cars verify nothing).
#
#   bench/scale.sh [REPEATS]        (default 3 runs per case; the median wall time is kept)
#
# Builds `v2x` in release mode, runs it under /usr/bin/time (GNU time, Debian package
# `time`), and prints a Markdown table and then one JSON object per case. Writes only to a
# temporary directory. Wall times on a shared, busy machine are noisy: compare user time
# and read the deliveries per second as the cost model.
set -euo pipefail
cd "$(dirname "$0")/.."
REPEATS=${1:-3}
command -v /usr/bin/time >/dev/null || { echo "needs GNU time: apt-get install -y time" >&2; exit 2; }
cargo build --release --quiet --bin v2x
V2X=$(cargo metadata --format-version 1 --no-deps | python3 -c 'import json,sys; print(json.load(sys.stdin)["target_directory"])')/release/v2x
TMP=$(mktemp -d)
trap 'rm -rf "$TMP"' EXIT
cp "$V2X" "$TMP/v2x"   # a private copy: a concurrent rebuild cannot swap it mid-run

# name | scenario | --set arguments; shorter scenario time for more cars (the cost is
# about quadratic in the cars within range of each other).
BASE=(
  "mil|scenarios/mil.toml|"
  "scale-0|scenarios/scale.toml|traffic.vehicles=0"
  "scale-1|scenarios/scale.toml|traffic.vehicles=1"
  "scale-10|scenarios/scale.toml|traffic.vehicles=10"
  "scale-100|scenarios/scale.toml|traffic.vehicles=100"
  "scale-1000|scenarios/scale.toml|traffic.vehicles=1000 run.duration_s=2"
  # Cars that need nothing from others (traffic.receive = "none"): only the RSU and the
  # ego receive, so the cost grows with the deliveries made, about linearly in the cars.
  "tx-only-100|scenarios/scale.toml|traffic.vehicles=100 traffic.receive=none"
  "tx-only-1000|scenarios/scale.toml|traffic.vehicles=1000 traffic.receive=none"
  "tx-only-1000-channel|scenarios/scale.toml|traffic.vehicles=1000 traffic.receive=none link.model=channel"
  # 10,000 cars 10 m apart along 100 km at 20 m/s, the RSU and ego near the middle.
  "tx-only-10000-100km|scenarios/scale.toml|traffic.vehicles=10000 traffic.spacing_m=10 traffic.start_m=50000 traffic.speed_mps=20 traffic.receive=none run.duration_s=5"
  "tx-only-10000-100km-channel|scenarios/scale.toml|traffic.vehicles=10000 traffic.spacing_m=10 traffic.start_m=50000 traffic.speed_mps=20 traffic.receive=none link.model=channel run.duration_s=5"
)
CASES=()
for c in "${BASE[@]}"; do
  CASES+=("$c" "${c%%|*}-unsecured|$(cut -d'|' -f2 <<<"$c")|$(cut -d'|' -f3 <<<"$c") security.mode=unsecured")
done

: > "$TMP/results.jsonl"
for c in "${CASES[@]}"; do
  IFS='|' read -r name scenario sets <<<"$c"
  args=()
  for s in $sets; do args+=(--set "$s"); done
  for r in $(seq "$REPEATS"); do
    out="$TMP/out-$name-$r"
    /usr/bin/time -f '%e %U %S %M' -o "$TMP/time" "$TMP/v2x" run "$scenario" --out "$out" "${args[@]}" >/dev/null
    read -r wall user sys rss < "$TMP/time"
    python3 - "$name" "$scenario" "$sets" "$out" "$wall" "$user" "$sys" "$rss" >> "$TMP/results.jsonl" <<'PY'
import csv, glob, json, sys
name, scenario, sets, out, wall, user, sys_s, rss = sys.argv[1:]
metrics = json.load(open(glob.glob(out + "/*/metrics.json")[0]))
rows = list(csv.reader(open(glob.glob(out + "/*/trajectory.csv")[0])))
sim_s = float(rows[-1][0])
link = metrics.get("link", {})
verify = [metrics.get("messages", {}).get("verify")]
verify += [s["stats"].get("verify") for s in metrics.get("senders", [])]
verified = sum(v["verified"] + v["refused"] for v in verify if v)
print(json.dumps({
    "case": name, "scenario": scenario, "set": sets, "scenario_s": sim_s,
    "wall_s": float(wall), "user_s": float(user), "sys_s": float(sys_s),
    "peak_rss_kib": int(rss), "transmitted": link.get("transmitted"),
    "delivered": link.get("delivered"), "spdus_verified": verified,
}))
PY
  done
done

python3 - "$TMP/results.jsonl" <<'PY'
import json, statistics, sys
runs = [json.loads(l) for l in open(sys.argv[1])]
cases = []
for name in dict.fromkeys(r["case"] for r in runs):
    rs = sorted((r for r in runs if r["case"] == name), key=lambda r: r["wall_s"])
    m = rs[len(rs) // 2]
    wall = max(m["wall_s"], 0.01)  # GNU time's resolution
    user = max(statistics.median(r["user_s"] + r["sys_s"] for r in rs), 0.01)
    d = m["delivered"] or 0
    cases.append(dict(m, runs=len(rs),
                      scenario_s_per_wall_s=round(m["scenario_s"] / wall, 3),
                      scenario_s_per_cpu_s=round(m["scenario_s"] / user, 3),
                      delivered_per_cpu_s=round(d / user),
                      cpu_us_per_delivery=round(user * 1e6 / d, 2) if d else None))
print("| case | scenario s | wall s (median of %d) | CPU s | scenario s / wall s | scenario s / CPU s | frames sent | deliveries | CPU µs / delivery | peak RSS (MiB) |" % len(runs[:1] and [r for r in runs if r["case"] == cases[0]["case"]]))
print("|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|")
for c in cases:
    print("| %s | %.1f | %.2f | %.2f | %s | %s | %s | %s | %s | %.1f |" % (
        c["case"], c["scenario_s"], c["wall_s"], c["user_s"] + c["sys_s"],
        c["scenario_s_per_wall_s"], c["scenario_s_per_cpu_s"], c["transmitted"],
        c["delivered"], c["cpu_us_per_delivery"], c["peak_rss_kib"] / 1024))
print()
print("| case | extra CPU s signed | SPDUs signed | SPDUs verified | extra CPU µs per signed + verified SPDU |")
print("|---|---:|---:|---:|---:|")
by = {c["case"]: c for c in cases}
for c in cases:
    u = by.get(c["case"] + "-unsecured")
    if not u:
        continue
    extra = (c["user_s"] + c["sys_s"]) - (u["user_s"] + u["sys_s"])
    ops = (c["transmitted"] or 0) + c["spdus_verified"]
    c["security_extra_cpu_s"] = round(extra, 3)
    c["security_cpu_us_per_spdu"] = round(extra * 1e6 / ops, 1) if ops else None
    print("| %s | %.2f | %s | %s | %s |" % (c["case"], extra, c["transmitted"],
          c["spdus_verified"], c["security_cpu_us_per_spdu"]))
print()
print(json.dumps(cases, indent=1))
PY
