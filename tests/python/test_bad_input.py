"""Bad input (issue 2, point 8): an EcoError subclass in Python; on the command line one line
on stderr, exit code 2, no traceback."""

from __future__ import annotations

import pytest

import ecotraj
from conftest import SHORT, one_line_error, run_cli
from ecotraj.optimum import optimum

BAD_CYCLES = {
    "missing_column": ("time_s,speed_kmh\n0,1\n1,2\n", "missing column"),
    "nan": ("time_s,speed_mph\n0,1\n1,nan\n2,3\n", "line 3"),
    "negative_speed": ("time_s,speed_mph\n0,1\n1,-2\n2,3\n", "negative speed"),
    "non_increasing_time": ("time_s,speed_mph\n0,1\n2,2\n2,3\n", "increase strictly"),
    "text": ("time_s,speed_mph\n0,1\n1,fast\n2,3\n", "not a number"),
    "no_rows": ("time_s,speed_mph\n", "no data rows"),
}

# Scenario keywords that are wrong, with the parameter the error must name, as API keywords
# and as CLI flags.
BAD_SETTINGS = {
    "dt_zero": (dict(dt=0.0), ["--dt", "0"], "dt"),
    "dt_negative": (dict(dt=-0.1), ["--dt", "-0.1"], "dt"),
    "horizon_one_step": (dict(horizon=0.1), ["--horizon", "0.1"], "horizon"),
    "d_min_above_d_max": (dict(d_min=50.0, d_max=40.0), ["--d-min", "50", "--d-max", "40"], "d_min"),
    "d_min_equal_d_max": (dict(d_min=40.0, d_max=40.0), ["--d-min", "40", "--d-max", "40"], "d_min"),
    "window_outside": (dict(start=0.0, end=5000.0), ["--start", "0", "--end", "5000"], "window"),
    "window_reversed": (dict(start=300.0, end=200.0), ["--start", "300", "--end", "200"], "window"),
}



@pytest.mark.parametrize("case", sorted(BAD_CYCLES))
def test_bad_cycle_csv_api(case, write):
    text, needle = BAD_CYCLES[case]
    path = write(f"{case}.csv", text)
    with pytest.raises(ecotraj.DataError, match=needle) as e:
        ecotraj.Cycle.from_csv(str(path))
    assert str(path) in str(e.value)  # the error names the file
    assert e.value.path == str(path)
    with pytest.raises(ecotraj.EcoError):
        ecotraj.simulate("truck", str(path), "flat")


@pytest.mark.parametrize("case", sorted(BAD_CYCLES))
def test_bad_cycle_csv_cli(case, write):
    text, needle = BAD_CYCLES[case]
    path = write(f"{case}.csv", text)
    one_line_error(run_cli("simulate", "--cycle", str(path)), needle, f"{case}.csv")
    one_line_error(run_cli("simulate", "--cycle", str(path), "--json"), needle)


def test_bad_cycle_arrays():
    with pytest.raises(ecotraj.InvalidParameterError, match="negative"):
        ecotraj.Cycle([0.0, 1.0], [1.0, -1.0])
    with pytest.raises(ecotraj.InvalidParameterError, match="increase"):
        ecotraj.Cycle([0.0, 0.0], [1.0, 1.0])
    with pytest.raises(ecotraj.InvalidParameterError, match="not finite"):
        ecotraj.Cycle([0.0, 1.0], [1.0, float("nan")])
    with pytest.raises(ecotraj.InvalidParameterError):
        ecotraj.Cycle([0.0], [1.0])


@pytest.mark.parametrize("mass", [0.0, -1200.0, float("nan")])
def test_vehicle_mass_not_positive_api(mass):
    with pytest.raises(ecotraj.InvalidParameterError, match="vehicle.mass") as e:
        ecotraj.Vehicle.preset("sedan", mass=mass)
    assert e.value.parameter == "vehicle.mass"
    params = ecotraj.Vehicle.sedan().to_dict() | {"mass": mass}
    with pytest.raises(ecotraj.InvalidParameterError, match="vehicle.mass"):
        ecotraj.Vehicle(**params)
    with pytest.raises(ecotraj.InvalidParameterError, match="vehicle.mass"):
        ecotraj.simulate({"base": "truck", "mass": mass}, "HWFET")


def test_vehicle_mass_not_positive_cli(write):
    path = write("light.json", '{"base": "truck", "mass": 0}')
    one_line_error(run_cli("simulate", "--vehicle", str(path)), "vehicle.mass")


@pytest.mark.parametrize("case", sorted(BAD_SETTINGS))
def test_bad_settings_api(case):
    kwargs, _, parameter = BAD_SETTINGS[case]
    with pytest.raises(ecotraj.InvalidParameterError) as e:
        ecotraj.simulate(**{**SHORT, **kwargs})
    assert e.value.parameter == parameter
    assert f"`{parameter}`" in str(e.value)


@pytest.mark.parametrize("case", sorted(BAD_SETTINGS))
def test_bad_settings_cli(case):
    _, flags, parameter = BAD_SETTINGS[case]
    one_line_error(run_cli("simulate", "--cycle", "HWFET", *flags), f"`{parameter}`")


@pytest.mark.parametrize(
    "flags, needle",
    [
        (["--cycle", "NOPE"], "unknown cycle"),
        (["--road", "bumpy"], "unknown road"),
        (["--vehicle", "bus"], "unknown vehicle"),
        (["--planner", "simplex"], "unknown planner"),
        (["--cycle", "does_not_exist.csv"], "cannot read"),
        (["--horizon", "five"], "invalid float"),
        (["--no-such-flag"], "unrecognized arguments"),
    ],
)
def test_other_bad_input_cli(flags, needle):
    one_line_error(run_cli("simulate", *flags), needle)


def test_unknown_names_api():
    with pytest.raises(ecotraj.UnknownNameError) as e:
        ecotraj.simulate("truck", "NOPE")
    assert (e.value.kind, e.value.name) == ("cycle", "NOPE")
    with pytest.raises(ecotraj.UnknownNameError):
        ecotraj.Road.preset("bumpy")
    with pytest.raises(ecotraj.InvalidParameterError):
        ecotraj.simulate(**SHORT, horizon="long")
    with pytest.raises(ecotraj.DataError):
        ecotraj.Road.from_csv("does_not_exist.csv")


# --- the hardening cases: sizes, meaningless input, wrong types (each was an abort, a panic,
# a traceback or a silently wrong exit 0 before) -----------------------------------------------

TRUCK_JSON = '{"base": "truck", "mass": %s}'
FUEL_1E300 = '{"o": [1e300, 0, 0, 0, 0], "c": [0, 0, 0], "idle_rate": 0.05}'

# (files to write, CLI arguments ({name} is a written file's path), words of the one-line error)
BAD_CLI = {
    "cycle_ends_at_1e12_s": ({"c.csv": "time_s,speed_m_s\n0,10\n1e12,10\n"}, ["--cycle", "{c.csv}"], ["`dt`", "at most 1000000"]),
    "cycle_time_1e300": ({"c.csv": "time_s,speed_m_s\n0,10\n1e300,10\n"}, ["--cycle", "{c.csv}"], ["`dt`", "at most"]),
    "dt_1e-7": ({}, ["--dt", "1e-7", "--horizon", "1e-6"], ["`dt`", "at most 1000000"]),
    "horizon_1e6": ({}, ["--horizon", "1e6"], ["`horizon`", "at most 2000"]),
    "dt_beyond_the_window": ({}, ["--dt", "50", "--horizon", "200", "--start", "12", "--end", "40"], ["`dt`"]),
    "fuel_coefficients_1e300": ({"m.json": FUEL_1E300}, ["--fuel-model", "{m.json}"], ["fuel.o0"]),
    "mass_true": ({"v.json": TRUCK_JSON % "true"}, ["--vehicle", "{v.json}"], ["vehicle.mass", "boolean"]),
    "mass_1e-300": ({"v.json": TRUCK_JSON % "1e-300"}, ["--vehicle", "{v.json}"], ["vehicle.mass", "must lie in"]),
    "both_speed_columns": ({"c.csv": "time_s,speed_mph,speed_m_s\n0,1,0.44\n10,1,0.44\n"}, ["--cycle", "{c.csv}"],
                           ["speed_m_s", "speed_mph", "only one"]),
    "d_min_negative": ({}, ["--d-min", "-40", "--d-max", "10"], ["`d_min`", "> 0"]),
}


@pytest.mark.parametrize("case", sorted(BAD_CLI))
def test_hardening_cases_cli(case, write):
    files, args, words = BAD_CLI[case]
    paths = {name: str(write(name, text)) for name, text in files.items()}
    args = [paths[a[1:-1]] if a.startswith("{") else a for a in args]
    one_line_error(run_cli("simulate", *args), *words)


def test_hardening_cases_api(write):
    with pytest.raises(ecotraj.InvalidParameterError, match="d_init"):
        ecotraj.simulate(**SHORT, d_init=0.0)
    with pytest.raises(ecotraj.InvalidParameterError, match="d_min"):
        ecotraj.simulate(**SHORT, d_min=-40.0, d_max=10.0)
    with pytest.raises(ecotraj.InvalidParameterError, match="vehicle.mass"):
        ecotraj.simulate({"base": "truck", "mass": True}, "HWFET")
    with pytest.raises(ecotraj.InvalidParameterError, match="fuel.c1"):
        ecotraj.simulate(**SHORT, fuel_model={"o": [0.1, 0, 0, 0, 0], "c": [0, 1e300, 0], "idle_rate": 0.05})


# Python calls that raised TypeError or OverflowError: each must raise the documented class.
WRONG_TYPES = {
    "road_sines_text_theta0": (lambda: ecotraj.Road.sines("a", [0.01], [100.0]), "road.theta0"),
    "road_sines_text_amplitude": (lambda: ecotraj.Road.sines(0.0, ["x"], [100.0]), "road.amplitudes"),
    "vehicle_missing_parameters": (lambda: ecotraj.Vehicle(mass=1000), "vehicle"),
    "vehicle_text_mass": (lambda: ecotraj.Vehicle.sedan().replace(mass="heavy"), "vehicle.mass"),
    "vehicle_bool_mass": (lambda: ecotraj.Vehicle.preset("truck", mass=True), "vehicle.mass"),
    "cycle_name_not_text": (lambda: ecotraj.Cycle([0.0, 1.0], [1.0, 1.0], name=5), "cycle.name"),
    "record_problems_every_2_70": (lambda: ecotraj.simulate(**SHORT, record_problems_every=2**70), "record_problems_every"),
    "progress_not_callable": (lambda: ecotraj.simulate(**SHORT, progress=5), "progress"),
    "solve_horizon_not_a_dict": (lambda: ecotraj.solve_horizon("qp", 5), "problem"),
    "optimum_text_dt": (lambda: optimum(dt="x"), "dt"),
}


@pytest.mark.parametrize("case", sorted(WRONG_TYPES))
def test_wrong_types_raise_the_documented_errors(case):
    call, parameter = WRONG_TYPES[case]
    with pytest.raises(ecotraj.InvalidParameterError) as e:
        call()
    assert f"`{parameter}`" in str(e.value), str(e.value)


def test_missing_vehicle_parameters_are_named():
    with pytest.raises(ecotraj.InvalidParameterError) as e:
        ecotraj.Vehicle(mass=1000)
    for name in ("frontal_area", "drag_coefficient", "fuel_o", "idle_rate"):
        assert name in str(e.value)


def test_table_bad_input_cli(tmp_path, write):
    out = str(tmp_path / "t")
    grid = ["--vehicles", "truck", "--cycles", "HWFET", "--roads", "flat", "--planners", "qp", "--horizons", "5",
            "--slope-prediction", "on", "--start", "100", "--end", "102", "--no-progress", "--no-bound",
            "--fig3", "none", "--out", out]
    # --dt 0 was a ZeroDivisionError in the run's cost.
    one_line_error(run_cli("table", *grid, "--dt", "0"), "`dt`", "> 0")
    one_line_error(run_cli("table", *grid, "--horizons", "0"), "`horizon`")
    # A weights file not in UTF-8 was a UnicodeDecodeError.
    latin = tmp_path / "w.toml"
    latin.write_bytes("# poids: réglés\nw1 = 0.2\n".encode("latin-1"))
    one_line_error(run_cli("table", *grid, "--weights-file", str(latin)), "w.toml", "UTF-8")


def test_a_journal_record_without_its_summary_is_run_again(tmp_path):
    import json

    out = tmp_path / "t"
    grid = ["--vehicles", "truck", "--cycles", "HWFET", "--roads", "flat", "--planners", "qp", "--horizons", "5",
            "--slope-prediction", "on", "--start", "100", "--end", "102", "--no-progress", "--no-bound",
            "--fig3", "none", "--out", str(out)]
    first = run_cli("table", *grid)
    assert first.returncode == 0, first.stderr
    journal = out / "runs.jsonl"
    rec = json.loads(journal.read_text().splitlines()[0])
    del rec["summary"]
    journal.write_text(json.dumps(rec) + "\n")
    again = run_cli("table", *grid)  # was a KeyError in the tables
    assert again.returncode == 0, again.stderr
    assert "Traceback" not in again.stderr
    assert "1 run now" in again.stderr, again.stderr
    recs = [json.loads(x) for x in journal.read_text().splitlines()]
    assert recs[-1]["status"] == "ok" and "ego" in recs[-1]["summary"]
