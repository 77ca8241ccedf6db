"""Property tests (hypothesis) of the Python-side parsers and the command line: whatever the
input, the outcome is a result or a documented error (an EcoError subclass; on the command
line one line on stderr and exit code 2), never another exception. Derandomised with a fixed
number of examples, so that CI runs the same cases every time in a few seconds."""

from __future__ import annotations

import json
import math
import os
import tempfile
from typing import Any, Callable

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import ecotraj
from ecotraj import sweep
from ecotraj.cli import main
from ecotraj.fit import load_fuel_model
from ecotraj.simulation import load_vehicle

FAST = settings(derandomize=True, max_examples=60, deadline=None, database=None,
                suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])

json_scalars = st.one_of(st.none(), st.booleans(), st.integers(-10**20, 10**20),
                         st.floats(allow_nan=False, allow_infinity=False), st.text(max_size=5))
json_values = st.recursive(json_scalars, lambda inner: st.lists(inner, max_size=6) | st.dictionaries(st.text(max_size=4), inner, max_size=3),
                           max_leaves=8)
VEHICLE_KEYS = ["base", "name", "mass", "frontal_area", "air_density", "drag_coefficient", "rolling_resistance",
                "gravity", "v_max", "u_max", "b_max", "fuel_o", "fuel_c", "idle_rate", "colour"]


def _write(text: str, suffix: str, binary: bool = False) -> str:
    fd, path = tempfile.mkstemp(suffix=suffix)
    with os.fdopen(fd, "wb" if binary else "w") as f:
        f.write(text)
    return path


def _loaded(load: Callable[[str], Any], text: Any, suffix: str, binary: bool = False) -> Any:
    """What `load` reads from a file of `text`, or None where it raised an EcoError (any other
    exception fails the test)."""
    path = _write(text, suffix, binary)
    try:
        return load(path)
    except ecotraj.EcoError:
        return None
    finally:
        os.unlink(path)


@FAST
@given(st.dictionaries(st.sampled_from(VEHICLE_KEYS), json_values, max_size=6),
       st.sampled_from([None, "truck", "sedan", "bus", 3]))
def test_vehicle_json_gives_a_vehicle_or_an_eco_error(params, base):
    if base is not None:
        params = {**params, "base": base}
    v = _loaded(load_vehicle, json.dumps(params), ".json")
    assert v is None or (50 <= v.mass <= 1e5 and math.isfinite(v.k1) and v.k1 > 0)


@FAST
@given(st.dictionaries(st.sampled_from(["o", "c", "idle_rate", "fit"]), json_values, max_size=4))
def test_fuel_model_json_gives_a_model_or_an_eco_error(model):
    m = _loaded(load_fuel_model, json.dumps(model), ".json")
    assert m is None or (len(m["o"]) == 5 and len(m["c"]) == 3 and all(abs(x) <= 1000 for x in [*m["o"], *m["c"]]))


toml_lines = st.lists(st.one_of(
    st.sampled_from(["w1 = 0.2", "[qp]", "[sqp]", "preset = \"paper-sqp\"", "d_min = -3", "w3 = true", "d_max = 1e400",
                     "colour = 2", "[qp.x]", "x = [1, 2]", "= 3", "w2 = \"a\"", "d_init = 60"]),
    st.text(max_size=8)), max_size=6)


@FAST
@given(toml_lines, st.booleans())
def test_weights_file_gives_settings_or_an_eco_error(lines, latin1):
    text = "\n".join(lines) + "\n"
    data = text.encode("latin-1", "replace") if latin1 else text.encode("utf-8", "surrogatepass")
    w = _loaded(sweep.load_weights, data, ".toml", binary=True)
    assert w is None or ("*" in w and all(isinstance(t, dict) for t in w.values()))


csv_fields = st.one_of(st.floats(-1e3, 1e13, allow_nan=False).map(repr), st.sampled_from(["", "nan", "1e300", "x", "-0"]))


@FAST
@given(st.lists(st.sampled_from(["time_s", "speed_mph", "speed_m_s", "distance_m", "grade_rad", "elevation_m"]),
                max_size=3, unique=True),
       st.lists(st.lists(csv_fields, min_size=1, max_size=3), max_size=6))
def test_cycle_and_road_csv_give_a_value_or_an_eco_error(header, rows):
    text = ",".join(header) + "\n" + "\n".join(",".join(r) for r in rows) + "\n"
    path = _write(text, ".csv")
    try:
        for load in (ecotraj.Cycle.from_csv, ecotraj.Road.from_csv):
            try:
                load(path)
            except ecotraj.EcoError:
                pass
    finally:
        os.unlink(path)


numbers = st.one_of(st.floats(allow_nan=True, allow_infinity=True), st.integers(-10**30, 10**30), st.text(max_size=3),
                    st.booleans(), st.none(), st.lists(st.floats(-1, 1), max_size=4))


@FAST
@given(st.dictionaries(st.sampled_from(VEHICLE_KEYS[1:-1]), numbers, max_size=13), numbers, numbers, numbers)
def test_constructors_raise_only_eco_errors(vehicle_kwargs, a, b, c):
    for call in (lambda: ecotraj.Vehicle(**vehicle_kwargs), lambda: ecotraj.Vehicle.truck().replace(**vehicle_kwargs),
                 lambda: ecotraj.Road.sines(a, [b] if not isinstance(b, list) else b, [c] if not isinstance(c, list) else c),
                 lambda: ecotraj.Cycle([0.0, 1.0] if a is None else a, [1.0, 1.0] if b is None else b),
                 lambda: ecotraj.Road.from_grade([0.0, 10.0], [0.0, 0.01] if c is None else c)):
        try:
            call()
        except ecotraj.EcoError:
            pass


flag_values = st.one_of(st.sampled_from(["0", "-1", "nan", "inf", "1e300", "1e-9", "abc", "", "0.1", "0.2", "1", "2"]),
                        st.floats(-1e6, 1e6, allow_nan=False).map(repr))


@settings(derandomize=True, max_examples=40, deadline=None, database=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])
@given(st.dictionaries(st.sampled_from(["--dt", "--horizon", "--start", "--end", "--d-min", "--d-max", "--w1", "--w3"]),
                       flag_values, max_size=4))
def test_simulate_cli_exits_0_or_2_with_one_line(capsys, flags):
    # A short window unless the flags move it: every run here stays well under a second.
    args = {"--start": "100", "--end": "103", **flags}
    if "--dt" in flags:
        args.setdefault("--horizon", "1")
    argv = ["simulate", "--json"] + [x for kv in args.items() for x in kv]
    try:
        rc = main(argv)
    except SystemExit as e:  # argparse: a value that is not a number
        rc = e.code
    out, err = capsys.readouterr()
    assert rc in (0, 2), (argv, rc, err)
    if rc == 2:
        assert len(err.strip().splitlines()) == 1 and "Traceback" not in err, (argv, err)
    else:
        s = json.loads(out)
        e = s["ego"]
        for k in ("distance_m", "fuel_ml", "l_per_100km", "mean_speed_m_s", "min_gap_m"):
            assert e[k] is not None and math.isfinite(e[k]), (argv, k, e[k])
