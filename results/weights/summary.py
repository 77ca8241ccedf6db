"""Usage: python summary.py DIR [DIR ...] (`ecotraj table --out` folders, each run with one
weights file `w.toml`).

`terminal_cost/matrix.py`'s table with the weights: percent above the clairvoyant bound per
w1, w2, vehicle, forecast and terminal cost, one column per horizon, the steps below d_min
and the emergency steps summed over the horizons, and the time-weighted RMS acceleration."""
import pathlib, sys, tomllib
from collections import defaultdict

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[1] / "terminal_cost"))
from matrix import add, cells, horizons_of, runs  # noqa: E402

acc = defaultdict(lambda: defaultdict(float))
for out in sys.argv[1:]:
    with open(f"{out}/w.toml", "rb") as f:
        w = tomllib.load(f)["sqp"]
    for i, e, b in runs(out):
        row = (w.get("w1", 0.1), w.get("w2", 5.0), i["vehicle"], i.get("forecast", "constant-acceleration"),
               i.get("terminal_cost") or "none")
        add(acc[row], i["horizon_s"], e, b)
horizons = horizons_of(acc)
print("| w1 | w2 | vehicle | forecast | terminal cost | " + " | ".join(f"H = {h:g} s" for h in horizons)
      + " | below d_min | emergency | RMS accel (m/s^2) |")
print("| ---: | ---: | --- | --- | --- | " + " | ".join("---:" for _ in horizons) + " | ---: | ---: | ---: |")
for row in sorted(acc, key=lambda r: (r[2], r[3], r[4], -r[0], -r[1])):
    a = acc[row]
    print(f"| {row[0]:g} | {row[1]:g} | {row[2]} | {row[3]} | {row[4]} | " + " | ".join(cells(a, horizons))
          + f" | {int(a['below'])} | {int(a['emerg'])} | {(a['a2t'] / a['t']) ** 0.5:.3f} |")
