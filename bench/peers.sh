#!/usr/bin/env bash
# Side-by-side codec speed (BENCHMARKS.md, "Codec against its peers"): v2x-codec (rasn,
# Rust) against asn1c (C, Debian's 0.9.28 with -gen-PER) and asn1tools (Python), all three
# built from the project's own v2x-codec/asn/*.asn, on the same inputs:
#   bsm  the 327 real BSM MessageFrames of ../shared/vectors/bsm_hex.txt
#   qw   the distinct QueueWarning MessageFrames the RSU and the UAV-borne OBU broadcast
#        in `v2x run scenarios/quick.toml` (read back from their pcaps with
#        `v2x decode --input pcap --format jer` and re-encoded with `v2x encode --format jer`)
# Decode is the MessageFrame, then the inner message from its value octets (as
# v2x_codec::decode_frame does); encode is the inner message, then the MessageFrame
# around it (as encode_frame_into does). Each harness calibrates its repetitions to
# >= 50 ms per round and reports the median (and minimum) of 11 rounds, in ns/frame.
#
#   bench/peers.sh            prints a Markdown table, then the JSON of every figure
#
# Manual benchmark: not part of `cargo test` or CI. Installs what it lacks from the
# package registries (apt-get install asn1c; pip install asn1tools). Everything generated
# (asn1c's C code, the harness binary, the input files) lives in a temporary directory
# that is removed at the end; none of it is committed.
set -euo pipefail
cd "$(dirname "$0")/.."
ROOT=$PWD
VECTORS=${V2X_VECTORS:-$ROOT/../shared/vectors/bsm_hex.txt}

if ! command -v asn1c >/dev/null; then
  SUDO=$([ "$(id -u)" = 0 ] || echo sudo)
  $SUDO apt-get install -y asn1c >&2
fi
python3 -c 'import asn1tools' 2>/dev/null || python3 -m pip install --quiet asn1tools >&2

TMP=$(mktemp -d)
trap 'rm -rf "$TMP"' EXIT

# Inputs.
cp "$VECTORS" "$TMP/bsm.hex"
cargo build --release --quiet --bin v2x
V2X=$(cargo metadata --format-version 1 --no-deps | python3 -c 'import json,sys; print(json.load(sys.stdin)["target_directory"])')/release/v2x
"$V2X" run scenarios/quick.toml --profile single-sigmoid --out "$TMP/run" >/dev/null
for pcap in "$TMP"/run/single-sigmoid/pcap/rsu-*.pcap "$TMP"/run/single-sigmoid/pcap/uav-*.pcap; do
  "$V2X" decode --input pcap --format jer "$pcap"
done | python3 -c '
import json, sys
seen = set()
for line in sys.stdin:
    d = json.loads(line)
    if d.get("messageId") == 248:
        v = json.dumps({"messageId": 248, "value": d["value"]}, sort_keys=True)
        if v not in seen:
            seen.add(v)
            print(v)
' | "$V2X" encode --format jer > "$TMP/qw.hex"
echo "inputs: $(wc -l < "$TMP/bsm.hex") BSM frames, $(wc -l < "$TMP/qw.hex") QueueWarning frames" >&2

# asn1c: generate from a copy of the ASN.1 (no tweaks needed for 0.9.28), build the harness.
mkdir -p "$TMP/asn1c"
cp v2x-codec/asn/*.asn "$TMP/asn1c/"
(cd "$TMP/asn1c" && asn1c -gen-PER -fcompound-names ./*.asn >/dev/null 2>&1 && rm -f converter-sample.c)
gcc -O2 -w -I"$TMP/asn1c" -o "$TMP/asn1c_harness" bench/asn1c_harness.c "$TMP"/asn1c/*.c

: > "$TMP/results.jsonl"
for set in bsm qw; do
  "$TMP/asn1c_harness" "$set" "$TMP/$set.hex" >> "$TMP/results.jsonl"
  python3 bench/asn1tools_harness.py v2x-codec/asn "$set" "$TMP/$set.hex" >> "$TMP/results.jsonl"
done
V2X_CODEC_PEERS="bsm=$TMP/bsm.hex,qw=$TMP/qw.hex" \
  cargo bench --quiet -p v2x-codec --bench codec 2>/dev/null >> "$TMP/results.jsonl"

python3 - "$TMP/results.jsonl" <<'PY'
import json, platform, subprocess, sys
rows = [json.loads(l) for l in open(sys.argv[1]) if l.startswith("{")]
by = {(r["set"], r["impl"]): r for r in rows}
names = {"bsm": "BSM (real vectors)", "qw": "QueueWarning (emulator)"}
print("| frames | implementation | decode ns/frame | encode ns/frame | our decode speed-up | our encode speed-up | re-encode mismatches |")
print("|---|---|---:|---:|---:|---:|---:|")
out = {"machine": {"cpu": next((l.split(":", 1)[1].strip() for l in open("/proc/cpuinfo") if l.startswith("model name")), platform.processor()),
                   "cores": __import__("os").cpu_count(), "kernel": platform.release()},
       "method": "median of 11 rounds of >= 50 ms, ns per frame", "results": []}
for s in ("bsm", "qw"):
    ours = by[(s, "v2x-codec")]
    for impl in ("v2x-codec", "asn1c", "asn1tools"):
        r = by[(s, impl)]
        sd = r["decode_ns"] / ours["decode_ns"]
        se = r["encode_ns"] / ours["encode_ns"]
        r = dict(r, our_decode_speedup=round(sd, 2), our_encode_speedup=round(se, 2))
        out["results"].append(r)
        print("| %s (%d) | %s | %.0f | %.0f | %s | %s | %d |" % (
            names[s], r["frames"], impl, r["decode_ns"], r["encode_ns"],
            "-" if impl == "v2x-codec" else "%.1fx" % sd,
            "-" if impl == "v2x-codec" else "%.1fx" % se, r["reencode_mismatches"]))
print()
print(json.dumps(out, indent=1))
PY
