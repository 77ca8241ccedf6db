"""Solve time against N for each planner, from one `ecotraj bench --json` run (all planners side
by side on the same recorded problems):

    ecotraj bench --horizons 2,5,10,20,50,100 --steps 50 --json > out/bench_scaling.json
    python benches/plot_scaling.py out/bench_scaling.json docs/bench_scaling.png
"""

from __future__ import annotations

import json
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402


def main(src: str, dst: str) -> None:
    doc = json.load(open(src))
    rows = doc["results"]
    fig, (ax, ax2) = plt.subplots(1, 2, figsize=(11, 4.2))
    for name in doc["scenario"]["planners"]:
        r = sorted((x for x in rows if x["planner"] == name), key=lambda x: x["stages"])
        n = [x["stages"] for x in r]
        p50 = [x["p50_ms"] for x in r]
        label = f"{name} ({x['description']})" if (x := r[0]) else name
        ax.plot(n, p50, "o-", label=label)
        ax2.plot(n, [1e3 * t / k for t, k in zip(p50, n)], "o-", label=name)
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("stages N")
    ax.set_ylabel("median solve time (ms)")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=7)
    ax2.set_xscale("log")
    ax2.set_yscale("log")
    ax2.set_xlabel("stages N")
    ax2.set_ylabel("median solve time per stage (us)")
    ax2.grid(True, which="both", alpha=0.3)
    sc = doc["scenario"]
    load = doc["machine"]["load_avg_before"]
    fig.suptitle(f"{sc['vehicle']}, {sc['cycle']} {sc['start_s']:g}..{sc['end_s']:g} s, {sc['road']}: "
                 f"{sc['steps']} recorded sqp closed-loop problems per N, warm; "
                 f"{doc['machine']['cpus']} CPUs, load {load[0]:.1f}", fontsize=9)
    fig.tight_layout()
    fig.savefig(dst, dpi=120)


if __name__ == "__main__":
    main(sys.argv[1], sys.argv[2])
