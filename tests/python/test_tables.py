"""Table I and II from synthetic records: the sums, the leader counted once per scenario,
failed runs left out (and the comparison restricted to the runs both agents completed), the
paper's agent names and the side-by-side with the paper's figures."""

from __future__ import annotations

import pytest

from ecotraj import sweep, tables


def _rec(spec, fuel, dist, time_s=100.0, solve=1.0, lfuel=10.0, ldist=1000.0, status="ok"):
    summary = {
        "ego": {"travel_time_s": time_s, "distance_m": dist, "fuel_ml": fuel, "solve_ms": {"mean": solve, "p95": 2 * solve, "max": 3 * solve},
                "planner_failures": 1, "acc_violations": 0, "emergency_steps": 0, "min_gap_m": 12.0},
        "leader": {"travel_time_s": time_s, "distance_m": ldist, "fuel_ml": lfuel},
    }
    return {"key": spec.key, "agent": spec.agent, "inputs": spec.inputs(), "status": status,
            "summary": summary if status == "ok" else None}


@pytest.fixture
def grid():
    return sweep.make_grid(["truck"], ["HWFET", "NYCC"], ["flat"], ["qp", "nlp"], [5], [True, False], start=100, end=200)


def test_sums_leader_once_and_failed_runs(grid):
    by = {(s.planner, s.cycle, s.slope_prediction): s for s in grid}
    recs = [
        _rec(by[("qp", "HWFET", True)], fuel=9.0, dist=1000.0, solve=1.0, lfuel=10.0, ldist=1000.0),
        _rec(by[("qp", "NYCC", True)], fuel=18.0, dist=1000.0, solve=3.0, lfuel=20.0, ldist=1000.0),
        _rec(by[("nlp", "HWFET", True)], fuel=8.0, dist=990.0, solve=10.0, lfuel=10.0, ldist=1000.0),
        _rec(by[("nlp", "NYCC", True)], fuel=0.0, dist=0.0, status="failed"),
    ]
    rows = {r.agent: r for r in tables.table1(grid, recs)}
    assert list(rows) == ["Truck-L", "Truck-QP-5", "Truck-NLP-5", "Truck-QP-5F", "Truck-NLP-5F"]
    L = rows["Truck-L"]
    assert (L.runs, L.runs_ok, L.fuel_ml, L.distance_m) == (2, 2, 30.0, 2000.0)  # each scenario once
    qp = rows["Truck-QP-5"]
    assert (qp.runs, qp.runs_ok, qp.fuel_ml, qp.distance_m, qp.time_s) == (2, 2, 27.0, 2000.0, 200.0)
    assert qp.l_per_100km == pytest.approx(1.35)
    assert qp.improvement_pct == pytest.approx(10.0)
    assert qp.solve_ms_mean == pytest.approx(2.0) and qp.solve_ms_p95_worst == 6.0 and qp.planner_failures == 2
    nlp = rows["Truck-NLP-5"]
    assert (nlp.runs, nlp.runs_ok) == (2, 1)
    assert nlp.improvement_pct == pytest.approx((1.0 - 8.0 * 100 / 990.0) / 1.0 * 100)  # vs its own leader runs
    md = tables.markdown(list(rows.values()))
    assert "| Truck-NLP-5 | 1/2 |" in md
    assert "| Truck-QP-5F | 0/2 | - |" in md

    c, f = tables.table2(grid, recs)
    assert (f.agent, f.baseline, f.runs) == ("Truck-NLP-5F", "Truck-QP-5F", 0)  # nothing run: no numbers
    assert (c.agent, c.baseline, c.runs) == ("Truck-NLP-5", "Truck-QP-5", 1)  # HWFET only: both completed
    assert c.fuel_saving_pct == pytest.approx((0.9 - 8.0 * 100 / 990.0) / 0.9 * 100)
    assert c.speed_loss_pct == pytest.approx(1.0)
    assert c.solve_time_multiple == pytest.approx(10.0)


def test_paper_comparison_names_and_values(grid):
    rows = tables.table1(grid, [_rec(s, fuel=15.0, dist=1000.0) for s in grid])
    text = tables.paper_comparison(rows)
    assert "| Truck-QP-5 | 2 |" in text and "15.3272" in text and "Truck-L" in text
    assert "Truck-QP-5F" not in text  # not in the paper's table
    assert sweep.agent_name("sedan", "sqp", 10.0, False) == "Sedan-SQP-10F"
    assert sweep.agent_name("trucks/heavy.json", "qp", 2.5, True) == "Heavy-QP-2.5"


def test_the_shipped_paper_table_is_self_consistent():
    # Each published row's L/100km and mean speed follow from its own sums (to the four
    # decimals printed), and only the leader rows have no solve time.
    assert len(tables.PAPER_TABLE1) == 14
    for agent, (time_s, dist, fuel, lkm, speed, _, solve_ms) in tables.PAPER_TABLE1.items():
        assert time_s == 13477.2, agent
        assert abs(100.0 * fuel / dist - lkm) < 6e-5, agent
        assert abs(dist / time_s - speed) < 6e-5, agent
        assert (solve_ms is None) == agent.endswith("-L"), agent
    assert tables.PAPER_TABLE1["Truck-NLP-5"][3] == 14.2306


def _ev_rec(spec, kwh, dist, lkwh, ldist=1000.0):
    ego = {"travel_time_s": 100.0, "distance_m": dist, "fuel_ml": None, "kwh": kwh, "regen_kwh": 0.1 * kwh,
           "friction_brake_kwh": 0.01, "solve_ms": {"mean": 1.0, "p95": 2.0, "max": 3.0}, "planner_failures": 0,
           "acc_violations": 0, "emergency_steps": 0, "min_gap_m": 12.0}
    leader = {"travel_time_s": 100.0, "distance_m": ldist, "fuel_ml": None, "kwh": lkwh, "regen_kwh": 0.0,
              "friction_brake_kwh": 0.02}
    return {"key": spec.key, "agent": spec.agent, "inputs": spec.inputs(), "status": "ok",
            "summary": {"ego": ego, "leader": leader}}


def test_ev_rows_sum_kwh_and_compare_kwh_per_100km():
    grid = sweep.make_grid(["bev-sedan"], ["HWFET", "NYCC"], ["flat"], ["qp", "nlp"], [5], [True], start=100, end=200)
    by = {(s.planner, s.cycle): s for s in grid}
    recs = [_ev_rec(by[("qp", "HWFET")], 0.18, 1000.0, 0.2), _ev_rec(by[("qp", "NYCC")], 0.1, 500.0, 0.1, 500.0),
            _ev_rec(by[("nlp", "HWFET")], 0.17, 990.0, 0.2), _ev_rec(by[("nlp", "NYCC")], 0.09, 500.0, 0.1, 500.0)]
    rows = {r.agent: r for r in tables.table1(grid, recs)}
    qp, lead = rows["Bev-sedan-QP-5"], rows["Bev-sedan-L"]
    assert qp.electric and lead.electric
    assert (lead.kwh, lead.distance_m) == (pytest.approx(0.3), 1500.0)
    assert qp.kwh_per_100km == pytest.approx(0.28e5 / 1500.0)
    assert qp.improvement_pct == pytest.approx((0.3 - 0.28) / 0.3 * 100)
    md = tables.markdown(list(rows.values()), tables.table1_columns(list(rows.values())))
    assert "kWh/100km" in md and "L/100km" not in md
    (c,) = tables.table2(grid, recs)
    assert c.electric
    assert c.fuel_saving_pct == pytest.approx((0.28 / 1500 - 0.26 / 1490) / (0.28 / 1500) * 100)
    assert c.l_per_100km == pytest.approx(0.26e5 / 1490) and c.baseline_l_per_100km == pytest.approx(0.28e5 / 1500)
    md2 = tables.markdown([c], tables.table2_columns([c]))
    assert "vs kWh/100km" in md2 and "L/100km" not in md2 and "fuel" not in md2
