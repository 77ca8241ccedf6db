"""The QP, SQP and (with the extra `nlp`) the CasADi/IPOPT NLP planner on the same scenario,
in the same Rust closed loop: fuel, comfort and solve time side by side.

    python examples/compare_planners.py
"""

import ecotraj
from ecotraj.compare import compare

planners = ["qp", "sqp"]
try:
    import casadi  # noqa: F401 (only to know whether the extra `nlp` is installed)

    planners.append("nlp")
except ImportError:
    print("(the extra `nlp` is not installed: pip install 'ecotraj[nlp]' to add the NLP planner)")

c = compare("truck", "HWFET", "steep", planners=planners, start=100, end=125)
print(c.table())
qp, sqp = (c.results[p].summary["ego"] for p in ("qp", "sqp"))
print(f"sqp spends {100 * (1 - sqp['fuel_ml'] / qp['fuel_ml']):.2f} % less fuel than qp on this window")
assert isinstance(c.results["qp"], ecotraj.SimulationResult)
