"""Smoke test of a built wheel, run by `make test-dist` with the Python of a fresh venv where
only the wheel (no extras) is installed: the wheel's tags, licences and stripped abi3 library,
the glibc it needs, and a short run through the API and the command line.

Usage: python tests/dist_smoke.py WHEEL
"""

from __future__ import annotations

import re
import subprocess
import sys
import zipfile
from importlib import metadata
from pathlib import Path

MANYLINUX_GLIBC = (2, 17)


PASSED = []


def check(ok: bool, what: str) -> None:
    if not ok:
        sys.exit(f"dist smoke test failed: {what}")
    PASSED.append(what)
    print(f"ok: {what}")


def main(wheel: str) -> None:
    name = Path(wheel).name
    check("-abi3-" in name and "manylinux_2_17_x86_64" in name, f"{name} is an abi3 manylinux_2_17 wheel")
    with zipfile.ZipFile(wheel) as z:
        files = z.namelist()
        check(any(f.endswith(".dist-info/licenses/LICENSE-MIT") for f in files)
              and any(f.endswith(".dist-info/licenses/LICENSE-APACHE") for f in files), "both licence files in the wheel")
    meta = metadata.metadata("ecotraj")
    check(meta["License-Expression"] == "MIT OR Apache-2.0", "licence expression in the metadata")
    import ecotraj
    import ecotraj._core as core

    so = Path(core.__file__)
    check(so.name == "_core.abi3.so", f"the extension is abi3 ({so.name})")
    sections = subprocess.run(["readelf", "-S", "-W", str(so)], capture_output=True, text=True, check=True).stdout
    check(".symtab" not in sections and ".debug_info" not in sections, "the extension is stripped")
    dyn = subprocess.run(["readelf", "-V", "-W", str(so)], capture_output=True, text=True, check=True).stdout
    needed = max((tuple(int(x) for x in m.groups()) for m in re.finditer(r"GLIBC_(\d+)\.(\d+)", dyn)), default=(0, 0))
    check(needed <= MANYLINUX_GLIBC, f"needs glibc {needed[0]}.{needed[1]} <= {MANYLINUX_GLIBC[0]}.{MANYLINUX_GLIBC[1]}")

    r = ecotraj.simulate(vehicle="truck", cycle="HWFET", road="steep", planner="sqp", start=100, end=130)
    check(r.steps == 300 and r.summary["ego"]["acc_violations"] == 0, f"a run with the bundled data: {r}")
    exe = [sys.executable, "-m", "ecotraj"]
    p = subprocess.run([*exe, "simulate", "--cycle", "NYCC", "--start", "100", "--end", "120", "--json"],
                       capture_output=True, text=True)
    check(p.returncode == 0 and '"planner": "qp"' in p.stdout, "python -m ecotraj simulate")
    p = subprocess.run([*exe, "simulate", "--planner", "nlp", "--start", "100", "--end", "120"], capture_output=True, text=True)
    check(p.returncode == 2 and "pip install 'ecotraj[nlp]'" in p.stderr and len(p.stderr.strip().splitlines()) == 1,
          "without the extra nlp: exit 2, one line naming it")
    p = subprocess.run([str(Path(sys.executable).parent / "ecotraj"), "fit", "--show-drivetrain"], capture_output=True, text=True)
    check(p.returncode == 0 and "gear_ratios" in p.stdout, "the ecotraj script; the shipped drivetrain")
    from ecotraj.tables import PAPER_TABLE1

    check("ecotraj/data/paper_table1.csv" in files and PAPER_TABLE1["Truck-NLP-5"][3] == 14.2306,
          "the paper's Table I shipped as package data")
    print(f"dist smoke test: {len(PASSED)} passed, 0 failed")


if __name__ == "__main__":
    main(sys.argv[1])
