"""Bad input (issue 2, point 8): an EcoError subclass in Python; on the command line one line
on stderr, exit code 2, no traceback."""

from __future__ import annotations

import pytest

import ecotraj
from conftest import SHORT, run_cli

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


def assert_one_line_exit_2(out, *needles):
    assert out.returncode == 2, (out.returncode, out.stdout, out.stderr)
    assert out.stdout == ""
    lines = out.stderr.splitlines()
    assert len(lines) == 1, out.stderr
    assert "Traceback" not in out.stderr
    for n in needles:
        assert n in lines[0], (n, lines[0])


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
    assert_one_line_exit_2(run_cli("simulate", "--cycle", str(path)), needle, f"{case}.csv")
    assert_one_line_exit_2(run_cli("simulate", "--cycle", str(path), "--json"), needle)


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
    assert_one_line_exit_2(run_cli("simulate", "--vehicle", str(path)), "vehicle.mass")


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
    assert_one_line_exit_2(run_cli("simulate", "--cycle", "HWFET", *flags), f"`{parameter}`")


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
    assert_one_line_exit_2(run_cli("simulate", *flags), needle)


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
