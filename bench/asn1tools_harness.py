#!/usr/bin/env python3
"""asn1tools side of bench/peers.sh: UPER decode and encode timing of
MessageFrames with asn1tools compiled from the project's v2x-codec/asn/*.asn.

Usage: asn1tools_harness.py ASN_DIR SET FILE   (FILE: one hex frame per line)

Prints one JSON object: ns/frame for decode and encode (median and minimum
over the timed rounds) and how many frames did not re-encode byte-exactly.
Decode is the MessageFrame, then the inner message by messageId from the
value octets; encode is the inner message, then the MessageFrame around it:
the same two steps as v2x_codec::decode_frame / encode_frame_into.
asn1tools' defaults are kept (constraints not checked on decode or encode).
"""

import glob
import json
import os
import sys
import time

import asn1tools

ROUNDS = 11
MIN_ROUND_NS = 50_000_000  # 50 ms
INNER = {20: "BasicSafetyMessage", 248: "QueueWarning", 249: "SpeedHarmonization"}


def main():
    if len(sys.argv) != 4:
        sys.stderr.write(__doc__)
        return 2
    asn_dir, set_name, path = sys.argv[1:]
    spec = asn1tools.compile_files(sorted(glob.glob(os.path.join(asn_dir, "*.asn"))), "uper")
    with open(path) as f:
        frames = [bytes.fromhex(line.strip()) for line in f if line.strip()]
    decode, encode = spec.decode, spec.encode

    def decode_one(b):
        mf = decode("MessageFrame", b)
        return mf["messageId"], decode(INNER[mf["messageId"]], mf["value"])

    def encode_one(mid, value):
        return encode("MessageFrame", {"messageId": mid, "value": encode(INNER[mid], value)})

    decoded = [decode_one(b) for b in frames]
    mismatches = sum(encode_one(m, v) != b for (m, v), b in zip(decoded, frames))

    def round_decode(reps):
        t0 = time.perf_counter_ns()
        for _ in range(reps):
            for b in frames:
                decode_one(b)
        return (time.perf_counter_ns() - t0) / (reps * len(frames))

    def round_encode(reps):
        t0 = time.perf_counter_ns()
        for _ in range(reps):
            for m, v in decoded:
                encode_one(m, v)
        return (time.perf_counter_ns() - t0) / (reps * len(frames))

    def measure(one_round):
        reps = 1
        while one_round(reps) * reps * len(frames) < MIN_ROUND_NS:
            reps *= 2
        t = sorted(one_round(reps) for _ in range(ROUNDS))
        return t[ROUNDS // 2], t[0]

    d, dmin = measure(round_decode)
    e, emin = measure(round_encode)
    print(json.dumps({
        "impl": "asn1tools", "set": set_name, "frames": len(frames),
        "decode_ns": round(d, 1), "decode_ns_min": round(dmin, 1),
        "encode_ns": round(e, 1), "encode_ns_min": round(emin, 1),
        "reencode_mismatches": mismatches,
    }))
    return 0


if __name__ == "__main__":
    sys.exit(main())
