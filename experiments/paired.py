#!/usr/bin/env python3
"""Paired differences of a sweep's runs against a baseline value of one axis, seed by seed.

Runs that differ only in that axis share their seed (and so, in SUMO runs, the same traffic
demand and driver randomness), so their difference isolates what the axis changes. Prints,
per other-axis point and per value, the mean difference against the baseline with its 95 %
confidence interval (Student t, n - 1 degrees of freedom) and the difference relative to the
baseline's mean. Standard library only.

    experiments/paired.py docs/experiments/dsh-traffic/results.csv traffic.dsh_share 0 \
        traffic.hard_brake_events traffic.fuel_l
"""
import csv
import math
import statistics
import sys

# Two-sided 95 % Student t quantiles by degrees of freedom (30+: normal).
T95 = {1: 12.706, 2: 4.303, 3: 3.182, 4: 2.776, 5: 2.571, 6: 2.447, 7: 2.365, 8: 2.306,
       9: 2.262, 10: 2.228, 15: 2.131, 20: 2.086, 30: 2.042}


def t95(df):
    best = max(k for k in T95 if k <= df) if df < 30 else 30
    return T95[best] if df < 30 else 1.96


def main(path, axis, baseline, metrics):
    rows = list(csv.DictReader(open(path, newline="")))
    if not rows:
        sys.exit(f"{path}: no runs")
    grid = [k for k in rows[0] if k in axes_of(path)]
    others = [k for k in grid if k != axis]
    by = {}
    for r in rows:
        by[(tuple(r[k] for k in others), r[axis], r["seed"])] = r
    points = sorted({tuple(r[k] for k in others) for r in rows})
    values = sorted({r[axis] for r in rows if r[axis] != baseline}, key=numeric_first)
    seeds = sorted({r["seed"] for r in rows}, key=int)
    for m in metrics:
        print(m)
        for p in points:
            base = [by.get((p, baseline, s), {}).get(m, "") for s in seeds]
            for v in values:
                diffs = []
                for s, b in zip(seeds, base):
                    x = by.get((p, v, s), {}).get(m, "")
                    if x != "" and b != "":
                        diffs.append(float(x) - float(b))
                label = ", ".join(f"{k}={x}" for k, x in zip(others, p))
                if len(diffs) < 2:
                    print(f"  {label} {axis}={v}: {len(diffs)} pairs")
                    continue
                mean = statistics.mean(diffs)
                ci = t95(len(diffs) - 1) * statistics.stdev(diffs) / math.sqrt(len(diffs))
                bmean = statistics.mean(float(b) for b in base if b != "")
                rel = f" ({100 * mean / bmean:+.1f} %)" if bmean else ""
                print(f"  {label} {axis}={v}: {mean:+.3f} ± {ci:.3f}{rel} over {len(diffs)} seeds")


def numeric_first(value):
    """Sort key: numbers by value, then names (a profile axis) as written."""
    try:
        return (0, float(value), "")
    except ValueError:
        return (1, 0.0, value)


def axes_of(results_path):
    """The grid's axes: the columns between `run` and `seed` in results.csv."""
    header = next(csv.reader(open(results_path, newline="")))
    return [k for k in header[: header.index("seed")] if k != "run"]


if __name__ == "__main__":
    if len(sys.argv) < 5:
        sys.exit(__doc__)
    main(sys.argv[1], sys.argv[2], sys.argv[3], sys.argv[4:])
