#!/usr/bin/env bash
# Issue 29's goals for signed traffic at scale, measured side by side in one invocation
# (BENCHMARKS.md, "Signed traffic at scale"): bench/security.sh's sign and verify rates
# against OpenSSL, then `v2x run` on the goal cases, once each, under GNU time:
#
#   tx-only-1000-signed     scale.toml, 1000 signing cars that only transmit, RSU and
#                           ego verifying (goal: >= 5x real time)
#   tx-only-1000-on-demand  the same with security.verify = "on_demand" (no goal)
#   receive-1000-unsecured  scale.toml as shipped, 1000 cars that all receive, 2 s,
#                           unsecured, --threads 2 (goal: >= 1x real time)
#   receive-1000-1-thread   the same with --threads 1 (goal: 2 threads >= 1.7x of 1)
#   tx-only-10000-100km     10,000 signing cars along 100 km, 5 s (goal: >= 1x)
#   mil-signed, mil-unsecured  scenarios/mil.toml (goal: signed CPU <= 2x unsecured)
#
#   bench/goals.sh          (installs nothing: needs GNU time, openssl, python3, cargo)
#
# Prints bench/security.sh's table, a Markdown table of the cases and the goals with
# yes/no. Writes only to a temporary directory. On a shared machine, stop other load
# first: the thread goal needs both cores.
set -euo pipefail
cd "$(dirname "$0")/.."
command -v /usr/bin/time >/dev/null || { echo "needs GNU time: apt-get install -y time" >&2; exit 2; }

echo "## bench/security.sh"
bench/security.sh
echo

cargo build --release --quiet --bin v2x
V2X=$(cargo metadata --format-version 1 --no-deps | python3 -c 'import json,sys; print(json.load(sys.stdin)["target_directory"])')/release/v2x
TMP=$(mktemp -d)
trap 'rm -rf "$TMP"' EXIT
cp "$V2X" "$TMP/v2x"

CASES=(
  "tx-only-1000-signed|scenarios/scale.toml|2|traffic.vehicles=1000 traffic.receive=none"
  "tx-only-1000-on-demand|scenarios/scale.toml|2|traffic.vehicles=1000 traffic.receive=none security.verify=on_demand"
  "receive-1000-unsecured|scenarios/scale.toml|2|traffic.vehicles=1000 run.duration_s=2 security.mode=unsecured"
  "receive-1000-1-thread|scenarios/scale.toml|1|traffic.vehicles=1000 run.duration_s=2 security.mode=unsecured"
  "tx-only-10000-100km|scenarios/scale.toml|2|traffic.vehicles=10000 traffic.spacing_m=10 traffic.start_m=50000 traffic.speed_mps=20 traffic.receive=none run.duration_s=5"
  "mil-signed|scenarios/mil.toml|2|"
  "mil-unsecured|scenarios/mil.toml|2|security.mode=unsecured"
)

echo "load before: $(cut -d' ' -f1-3 /proc/loadavg)"
: > "$TMP/results.jsonl"
for c in "${CASES[@]}"; do
  IFS='|' read -r name scenario threads sets <<<"$c"
  args=(--threads "$threads")
  for s in $sets; do args+=(--set "$s"); done
  out="$TMP/out-$name"
  /usr/bin/time -f '%e %U %S %M' -o "$TMP/time" "$TMP/v2x" run "$scenario" --out "$out" "${args[@]}" >/dev/null
  read -r wall user sys rss < "$TMP/time"
  python3 - "$name" "$out" "$wall" "$user" "$sys" "$rss" >> "$TMP/results.jsonl" <<'PY'
import csv, glob, json, sys
name, out, wall, user, sys_s, rss = sys.argv[1:]
metrics = json.load(open(glob.glob(out + "/*/metrics.json")[0]))
rows = list(csv.reader(open(glob.glob(out + "/*/trajectory.csv")[0])))
m = metrics.get("messages", {})
verify = [m.get("verify")] + [s["stats"].get("verify") for s in metrics.get("senders", [])]
refused = {}
for src in [m] + [s["stats"] for s in metrics.get("senders", [])]:
    for k, v in (src.get("dropped") or {}).items():
        refused[k] = refused.get(k, 0) + v
print(json.dumps({
    "case": name, "scenario_s": float(rows[-1][0]), "wall_s": float(wall),
    "cpu_s": float(user) + float(sys_s), "peak_rss_mib": int(rss) / 1024,
    "transmitted": metrics.get("link", {}).get("transmitted"),
    "verified": sum(v["verified"] for v in verify if v),
    "not_found": refused.get("signer_certificate_not_found", 0),
}))
PY
done
echo "load after:  $(cut -d' ' -f1-3 /proc/loadavg)"

python3 - "$TMP/results.jsonl" <<'PY'
import json, sys
rs = {r["case"]: r for r in map(json.loads, open(sys.argv[1]))}
print("| case | scenario s | wall s | CPU s | x real time | frames sent | SPDUs verified | signer_certificate_not_found | peak RSS (MiB) |")
print("|---|---:|---:|---:|---:|---:|---:|---:|---:|")
for r in rs.values():
    r["x"] = r["scenario_s"] / max(r["wall_s"], 0.01)
    print("| %s | %.1f | %.2f | %.2f | %.2f | %s | %s | %s | %.1f |" % (
        r["case"], r["scenario_s"], r["wall_s"], r["cpu_s"], r["x"], r["transmitted"],
        r["verified"], r["not_found"], r["peak_rss_mib"]))
print()
yes = lambda ok: "yes" if ok else "no"
x = lambda c: rs[c]["x"]
print("goal 1000 signing cars transmit-only >= 5x real time: %.2f %s" % (x("tx-only-1000-signed"), yes(x("tx-only-1000-signed") >= 5)))
print("goal 1000 receiving cars unsecured >= 1x real time: %.2f %s" % (x("receive-1000-unsecured"), yes(x("receive-1000-unsecured") >= 1)))
print("goal 10,000 signing cars along 100 km >= 1x real time: %.2f %s" % (x("tx-only-10000-100km"), yes(x("tx-only-10000-100km") >= 1)))
ratio = rs["mil-signed"]["cpu_s"] / max(rs["mil-unsecured"]["cpu_s"], 0.01)
print("goal mil.toml signed CPU <= 2x unsecured: %.2f %s" % (ratio, yes(ratio <= 2)))
speedup = rs["receive-1000-1-thread"]["wall_s"] / rs["receive-1000-unsecured"]["wall_s"]
print("goal 2 threads >= 1.7x of 1 (1000 receiving cars): %.2f %s" % (speedup, yes(speedup >= 1.7)))
PY
