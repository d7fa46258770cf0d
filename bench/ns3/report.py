#!/usr/bin/env python3
"""Side-by-side table (Markdown) and plot of bench/ns3/compare.sh's results.

    report.py DIR TAG NS3_TAG N1 N2 ...   reads DIR/ours-N{TAG}.json and
        DIR/ns3-N{NS3_TAG}.json, prints the tables, writes DIR/pdr{TAG}{NS3_TAG}.png
"""
import json
import sys


def main():
    out, tag, ns3_tag = sys.argv[1:4]
    counts = [int(n) for n in sys.argv[4:]]
    runs = {}
    for n in counts:
        ours = json.load(open(f"{out}/ours-{n}{tag}.json"))
        ns3 = json.load(open(f"{out}/ns3-{n}{ns3_tag}.json"))
        runs[n] = (ours, ns3)

    print("PDR of the pair (ours = v2x link characterize, link.model = \"channel\"; "
          "ns-3 = bench/ns3/dsrc_pdr, ns-3.37)\n")
    head = "| distance (m) |" + "".join(
        f" {n}: ours | {n}: ns-3 | {n}: diff |" for n in counts)
    print(head)
    print("|---:|" + "---:|---:|---:|" * len(counts))
    worst = {}
    distances = [r["distance_m"] for r in runs[counts[0]][0]["rows"]]
    for i, d in enumerate(distances):
        cells = []
        for n in counts:
            o = runs[n][0]["rows"][i]
            s = runs[n][1]["rows"][i]
            assert abs(o["distance_m"] - s["distance_m"]) < 1e-6
            diff = o["pdr"] - s["pdr"]
            worst[n] = max(worst.get(n, 0.0), abs(diff))
            cells.append(f" {o['pdr']:.3f} | {s['pdr']:.3f} | {diff:+.3f} |")
        print(f"| {d:g} |" + "".join(cells))
    print("| max abs diff |" + "".join(f" | | {worst[n]:.3f} |" for n in counts))

    print("\nChannel at the receiver and the transmitter's access delay\n")
    print("| contenders | receiver busy ratio at 50 m, ours | ns-3 | at 900 m, ours | ns-3 "
          "| tx access delay (ms), ours | ns-3 |")
    print("|---:|---:|---:|---:|---:|---:|---:|")
    for n in counts:
        o, s = runs[n]
        print(f"| {n} | {o['rows'][0]['busy_ratio']:.3f} | {s['rows'][0]['busy_ratio']:.3f} "
              f"| {o['rows'][-1]['busy_ratio']:.3f} | {s['rows'][-1]['busy_ratio']:.3f} "
              f"| {o['rows'][0]['access_delay_ms']:.3f} | {s['tx_access_delay_ms']:.3f} |")

    print("\nWall time per simulated second\n")
    print("| contenders | ours: runs x simulated s | ours wall (s) | ours s/sim-s per run "
          "| ns-3 sim s | ns-3 wall (s) | ns-3 s/sim-s | ns-3 / ours |")
    print("|---:|---:|---:|---:|---:|---:|---:|---:|")
    for n in counts:
        o, s = runs[n]
        ours_rate = o["wall_s"] / (o["runs"] * o["duration_s"])
        ns3_rate = s["wall_s"] / s["duration_s"]
        print(f"| {n} | {o['runs']} x {o['duration_s']:g} | {o['wall_s']:.2f} | {ours_rate:.4f} "
              f"| {s['duration_s']:g} | {s['wall_s']:.2f} | {ns3_rate:.4f} "
              f"| {ns3_rate / ours_rate:.1f} |")

    try:
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        return
    fig, ax = plt.subplots(figsize=(6.4, 3.6), dpi=100)
    colors = ["tab:blue", "tab:orange", "tab:red", "tab:green", "tab:purple"]
    for k, n in enumerate(counts):
        o, s = runs[n]
        c = colors[k % len(colors)]
        ax.plot(distances, [r["pdr"] for r in o["rows"]], "-o", color=c, ms=3,
                label=f"ours, {n} contenders")
        ax.plot(distances, [r["pdr"] for r in s["rows"]], "--s", color=c, ms=3,
                label=f"ns-3, {n} contenders")
    ax.set_xlabel("transmitter-receiver distance (m)")
    ax.set_ylabel("PDR")
    ax.set_ylim(0, 1.02)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, ncol=2)
    fig.tight_layout()
    fig.savefig(f"{out}/pdr{tag}{ns3_tag if ns3_tag != tag else ''}.png")


if __name__ == "__main__":
    main()
