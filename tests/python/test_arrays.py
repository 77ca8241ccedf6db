"""Every array the bindings take is read as its values, whatever its layout: strided and
reversed views, Fortran-order slices, structured-array columns, other byte orders and dtypes
give what a contiguous float64 copy gives; what is not a 1-D array of numbers is refused with
a typed error naming the parameter."""

from __future__ import annotations

import io
import json
from pathlib import Path

import numpy as np
import pytest

import ecotraj
from conftest import SHORT
from test_python_planner import HoldSpeed

FIXTURE = Path(__file__).resolve().parents[1] / "fixtures" / "horizon_problems.json"


def layouts(x: np.ndarray) -> dict[str, np.ndarray]:
    """The values of `x` (1-D float64) in several memory layouts, each equal to `x`."""
    n = len(x)
    wide = np.zeros((n, 3))
    wide[:, 1] = x
    fortran = np.asfortranarray(np.vstack([x, 2 * x]))  # a row of it is strided
    # A structured array with an int32 field: the float column's stride (12 bytes) is not a
    # multiple of its item size, and its values are unaligned.
    rec = np.zeros(n, dtype=[("i", "<i4"), ("x", "<f8")])
    rec["x"] = x
    text = "i,x\n" + "".join(f"{k},{v!r}\n" for k, v in enumerate(x.tolist()))
    genfromtxt = np.genfromtxt(io.StringIO(text), delimiter=",", names=True, dtype=None)
    views = {
        "every other of twice as many": np.repeat(x, 2)[::2],
        "reversed twice": x[::-1].copy()[::-1],
        "column of a 2-D array": wide[:, 1],
        "row of a Fortran-order array": fortran[0, :],
        "structured column (packed, int32 before)": rec["x"],
        "genfromtxt names=True column": genfromtxt["x"],
        "big-endian": x.astype(">f8"),
        "list": list(x),
    }
    for name, v in views.items():
        assert np.array_equal(np.asarray(v, dtype=float), x), name
    return views


def test_road_and_cycle_arrays_are_read_whatever_their_layout():
    road = ecotraj.Road.rolling()
    s = np.linspace(0.0, 3000.0, 41)
    want = road.grade(s.copy())
    assert np.all(np.isfinite(want)) and np.ptp(want) > 0
    t = np.arange(20.0) + 0.5
    v = np.linspace(0.0, 10.0, 20)
    base = ecotraj.Cycle(t, v)
    for (name, sv), tv, vv in zip(layouts(s).items(), layouts(t).values(), layouts(v).values()):
        np.testing.assert_array_equal(road.grade(sv), want, err_msg=name)
        np.testing.assert_array_equal(road.elevation(sv), road.elevation(s), err_msg=name)
        c = ecotraj.Cycle(tv, vv)
        np.testing.assert_array_equal(c.time, base.time, err_msg=name)
        np.testing.assert_array_equal(c.speed, base.speed, err_msg=name)
    g = ecotraj.Road.from_grade(layouts(s)["structured column (packed, int32 before)"], np.full(41, 0.01))
    assert g.grade(1500.0) == pytest.approx(0.01)


def test_other_dtypes_are_converted():
    road = ecotraj.Road.steep()
    s = np.arange(0, 2000, 50)
    want = road.grade(s.astype(np.float64))
    np.testing.assert_array_equal(road.grade(s.astype(np.int32)), want)
    np.testing.assert_array_equal(road.grade(s.astype(np.uint16)), want)
    s32 = (s + 0.3).astype(np.float32)
    np.testing.assert_array_equal(road.grade(s32), road.grade(s32.astype(np.float64)))
    assert road.grade(np.float32(100.0)) == road.grade(100.0)
    assert road.grade(np.array(100.0)) == road.grade(100.0)  # 0-d: a number


@pytest.mark.parametrize("bad, why", [
    (np.zeros((3, 2)), "shape [3, 2]"),
    (np.array(["a", "b"]), "dtype <U1"),
    (np.array([1 + 2j, 3j]), "dtype complex128"),
    ([[1.0, 2.0], [3.0, 4.0]], "shape [2, 2]"),
])
def test_what_is_not_a_1d_array_of_numbers_is_refused_naming_the_parameter(bad, why):
    with pytest.raises(ecotraj.InvalidParameterError, match=r"cycle\.time") as e:
        ecotraj.Cycle(bad, np.zeros(2))
    assert why in str(e.value)
    with pytest.raises(ecotraj.InvalidParameterError, match="`s`"):
        ecotraj.Road.flat().grade(bad)


def test_problem_dict_arrays_are_read_whatever_their_layout():
    entry = json.loads(FIXTURE.read_text())["problems"][5]["problem"]
    p = {**entry, **entry["weights"], **entry["band"], **entry["vehicle"],
         "fuel_o": entry["vehicle"]["fuel"]["o"], "fuel_c": entry["vehicle"]["fuel"]["c"],
         "idle_rate": entry["vehicle"]["fuel"]["idle_rate"]}
    for k in ("leader_s", "leader_v", "grade"):
        p[k] = np.asarray(p[k], dtype=float)
    want = ecotraj.solve_horizon("qp", p)
    views = {k: layouts(p[k]) for k in ("leader_s", "leader_v", "grade")}
    for name in views["leader_s"]:
        q = {**p, **{k: views[k][name] for k in views}, "fuel_o": layouts(np.asarray(p["fuel_o"]))[name]}
        got = ecotraj.solve_horizon("qp", q)
        for k in ("s", "v", "a", "u", "b"):
            np.testing.assert_array_equal(got[k], want[k], err_msg=f"{name}: {k}")


def test_a_python_planners_arrays_are_read_whatever_their_layout():
    want = ecotraj.simulate(**SHORT, planner=HoldSpeed())

    class Strided(HoldSpeed):
        def plan(self, p):
            r = super().plan(p)
            keys = ("s", "v", "a", "u", "b")
            block = np.asfortranarray(np.vstack([r[k] for k in keys]))  # each row strided
            out = {k: block[i, :] for i, k in enumerate(keys)}
            out["a"] = out["a"].astype(">f8")
            out["v"] = out["v"][::-1].copy()[::-1]
            return {**r, **out}

    got = ecotraj.simulate(**SHORT, planner=Strided())
    for k in ("v", "a", "s"):
        np.testing.assert_array_equal(got.trajectory[k], want.trajectory[k], err_msg=k)

    class TwoD(HoldSpeed):
        def plan(self, p):
            r = super().plan(p)
            return {**r, "a": np.vstack([r["a"], r["a"]])}

    with pytest.raises(ecotraj.PlannerError, match=r"`a` must be a 1-D array of numbers, got shape \[2, 50\]"):
        ecotraj.simulate(**SHORT, planner=TwoD())
