"""Usage: python summary.py [--only FORECAST/COST,..] DIR [DIR ...] (`ecotraj table --out` folders).

The gap to the clairvoyant bound (%, from sums over each vehicle's runs and bounds) per
vehicle x forecast x terminal cost x forecast fade, one column per horizon; the steps below
d_min and the emergency steps summed over the horizons, and the RMS acceleration (weighted
by time) over them. A row without a fade reads `none`. `--only` keeps the rows of these
forecast/terminal-cost pairs, e.g. `--only decaying-acceleration:3/energy-credit:0.5`."""
import os
import sys
from collections import defaultdict

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "terminal_cost"))
from matrix import add, cells, horizons_of, runs  # noqa: E402


def fade_of(inputs):
    f = inputs.get("tracking_fade")
    return "none" if f is None else f"{f:g}"


if __name__ == "__main__":
    args = sys.argv[1:]
    only = None
    if args and args[0] == "--only":
        only = {tuple(pair.split("/")) for pair in args[1].split(",")}
        args = args[2:]
    acc = defaultdict(lambda: defaultdict(float))
    for out in args:
        for i, e, b in runs(out):
            key = (i["vehicle"], i.get("forecast", "constant-acceleration"), i.get("terminal_cost", "none"), fade_of(i))
            if only is not None and key[1:3] not in only:
                continue
            add(acc[key], i["horizon_s"], e, b)
    horizons = horizons_of(acc)
    print("| vehicle | forecast | terminal cost | fade (s) | " + " | ".join(f"H = {h:g} s" for h in horizons)
          + " | below d_min | emergency | RMS accel (m/s^2) |")
    print("| --- | --- | --- | ---: | " + " | ".join("---:" for _ in horizons) + " | ---: | ---: | ---: |")
    order = lambda k: (k[0], k[1], k[2], -1.0 if k[3] == "none" else float(k[3]))  # noqa: E731
    for key in sorted(acc, key=order):
        a = acc[key]
        rms = (a["a2t"] / a["t"]) ** 0.5
        print(f"| {' | '.join(key)} | " + " | ".join(cells(a, horizons))
              + f" | {int(a['below'])} | {int(a['emerg'])} | {rms:.3f} |")
