"""`ecotraj fit` and `ecotraj.fit`: the fuel model from an engine map, its JSON shape, bad
maps and drivetrains (exit 2, one stderr line), the published fit quality with the paper's
sampling, and a fitted model as a vehicle's fuel model in `simulate`."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

import ecotraj
from ecotraj.fit import FitResult, fit_fuel_model, load_fuel_model, plot_fit, with_fuel_model

from conftest import SHORT, one_line_error, run_cli

ROOT = Path(__file__).resolve().parents[2]
ENGINES = ROOT / "crates" / "eco-core" / "data" / "engines"
MAP = ENGINES / "truck_bsfc_map.csv"
CURVE = ENGINES / "truck_max_torque.csv"
DRIVETRAIN = ENGINES / "truck_drivetrain.toml"

JSON_KEYS = ("o", "c", "samples", "mean_abs_error_ml_s", "mean_abs_error_general_ml_s", "max_abs_error_ml_s")

# A small regular map (speed fastest), its curve and a drivetrain, for the bad-input cases.
SMALL_MAP = "speed_rad_s,torque_nm,bsfc_g_per_kwh\n" + "".join(
    f"{w},{t},{300 + w / 10 - t / 10}\n" for t in (0, 100, 200) for w in (100, 200, 300)
)
SMALL_CURVE = "speed_rad_s,max_torque_nm\n100,150\n300,200\n"



# --- the command line -------------------------------------------------------------------------


def test_json_is_one_object_with_the_documented_keys():
    p = run_cli("fit", "--map", str(MAP), "--max-torque", str(CURVE), "--drivetrain", str(DRIVETRAIN), "--json")
    assert p.returncode == 0, p.stderr
    d = json.loads(p.stdout)  # exactly one object: json.loads rejects trailing text
    assert list(d)[: len(JSON_KEYS)] == list(JSON_KEYS)
    assert len(d["o"]) == 5 and len(d["c"]) == 3
    assert all(isinstance(x, float) for x in d["o"] + d["c"])
    assert d["samples"] == 5620 and d["dropped"] == 380
    assert 0 < d["mean_abs_error_general_ml_s"] < d["mean_abs_error_ml_s"] < d["max_abs_error_ml_s"]
    assert d["constrained"] is True and d["sampling"] == "physical"  # the published kind of fit
    assert min(d["o"] + d["c"]) >= 0


def test_unconstrained_fit_is_plain_least_squares_with_negative_coefficients():
    d = json.loads(run_cli("fit", "--json", "--unconstrained").stdout)
    assert d["constrained"] is False and min(d["o"] + d["c"]) < 0


def test_show_drivetrain_prints_a_template_that_fits_the_truck(tmp_path):
    p = run_cli("fit", "--show-drivetrain")
    assert p.returncode == 0, p.stderr
    assert p.stdout == DRIVETRAIN.read_text(encoding="utf-8")
    (tmp_path / "d.toml").write_text(p.stdout, encoding="utf-8")
    a = json.loads(run_cli("fit", "--json", "--drivetrain", str(tmp_path / "d.toml")).stdout)
    b = json.loads(run_cli("fit", "--json").stdout)
    assert a["o"] + a["c"] == pytest.approx(b["o"] + b["c"], rel=1e-9, abs=1e-9)  # TOML rounds the road load


def test_defaults_are_the_shipped_truck():
    a = json.loads(run_cli("fit", "--json", "--constrained").stdout)
    b = json.loads(
        run_cli("fit", "--map", str(MAP), "--max-torque", str(CURVE), "--drivetrain", str(DRIVETRAIN), "--json",
                "--constrained").stdout
    )
    assert a["map"] == "truck (shipped)" and a["drivetrain"] == "truck (shipped)"
    for k in JSON_KEYS:
        assert a[k] == pytest.approx(b[k], rel=1e-9, abs=1e-12), k


def test_readable_output_model_file_and_plot(tmp_path):
    out, fig = tmp_path / "MODEL.json", tmp_path / "fig2.png"
    p = run_cli("fit", "--constrained", "--out", str(out), "--plot", str(fig))
    assert p.returncode == 0, p.stderr
    for text in ("o0 =", "c2 =", "samples", "mean |error|, general", "max |error|", f"model written to {out}"):
        assert text in p.stdout, text
    m = json.loads(out.read_text())
    assert len(m["o"]) == 5 and len(m["c"]) == 3 and m["idle_rate"] == 0.058
    assert m["fit"]["constrained"] is True and m["fit"]["samples"] == 5620
    assert fig.stat().st_size > 20_000 and fig.read_bytes()[:4] == b"\x89PNG"


def test_help_lists_fit():
    p = run_cli("--help")
    assert "fit" in p.stdout
    p = run_cli("fit", "--help")
    assert p.returncode == 0 and "--max-torque" in p.stdout and "--sampling" in p.stdout


@pytest.mark.parametrize(
    "name, text, expect",
    [
        ("nonmono.csv", SMALL_MAP.replace("200,0,", "50,0,"), "not increasing"),
        ("nonmono_torque.csv", SMALL_MAP.replace(",200,", ",50,"), "not increasing"),
        ("nan.csv", SMALL_MAP.replace("200,100,310.0", "200,100,NaN"), "line 6"),
        ("nocol.csv", SMALL_MAP.replace("bsfc_g_per_kwh", "bsfc"), "missing column `bsfc_g_per_kwh`"),
        ("missing.csv", SMALL_MAP.replace("300,200,310.0\n", ""), "missing"),
        ("empty.csv", "", "empty.csv"),
    ],
)
def test_bad_maps_exit_2_with_one_line(write, name, text, expect):
    path = write(name, text)
    curve = write("curve.csv", SMALL_CURVE)
    line = one_line_error(run_cli("fit", "--map", str(path), "--max-torque", str(curve)))
    assert expect in line and name in line, line


def test_bad_curves_and_drivetrains_exit_2_with_one_line(write):
    bad_curve = write("curve.csv", "speed_rad_s,max_torque_nm\n100,150\n90,200\n")
    line = one_line_error(run_cli("fit", "--map", str(MAP), "--max-torque", str(bad_curve)))
    assert "curve.csv" in line and "not increasing" in line
    no_gears = write("d.toml", DRIVETRAIN.read_text().replace("[7.59, 5.06, 3.38, 2.25, 1.5, 1.0, 0.75]", "[]"))
    line = one_line_error(run_cli("fit", "--drivetrain", str(no_gears)))
    assert "no gears" in line, line
    typo = write("t.toml", DRIVETRAIN.read_text().replace("final_drive", "final_drvie"))
    line = one_line_error(run_cli("fit", "--drivetrain", str(typo)))
    assert "t.toml" in line and "final_drvie" in line, line
    line = one_line_error(run_cli("fit", "--map", str(MAP)))
    assert "--max-torque" in line
    line = one_line_error(run_cli("fit", "--map", str(ROOT / "absent.csv"), "--max-torque", str(CURVE)))
    assert "absent.csv" in line
    p = run_cli("fit", "--sampling", "bogus")
    assert p.returncode == 2 and len(p.stderr.strip().splitlines()) == 1


# --- the published fit quality ----------------------------------------------------------------


def test_paper_code_sampling_reaches_the_published_quality():
    """The paper's sampling as its authors' code computed it (no engine limits; see
    crates/eco-core/data/engines/README.md, "Reproducing the paper's fit"): the published mean absolute error
    (0.1047 ml/s over all samples, 0.0596 in the general region) is reached."""
    r = fit_fuel_model(constrained=True, sampling="paper-code")
    assert (r.samples, r.dropped) == (6000, 0)
    assert r.mean_abs_error_ml_s <= 0.1047
    assert r.mean_abs_error_general_ml_s <= 0.0596
    assert r.solver_status == "Solved"
    assert all(x >= 0 for x in r.o + r.c) and r.min_fitted_rate_ml_s >= r.idle_rate - 1e-9
    # The authors' own coefficients score the published figures on these samples.
    truck = ecotraj.Vehicle.truck()
    authors = FitResult(dict(r.report, o=truck.fuel_o, c=truck.fuel_c), r.model_json)
    g = r.gear_map
    err = np.abs(authors.rate(g["v"], g["u"]) - g["rate_ml_s"])
    general = (g["v"] > 5) & (g["v"] < 25) & (g["u"] > 0.1) & (g["u"] < 1.0)
    assert err.mean() == pytest.approx(0.1047, abs=2e-4)
    assert err[general].mean() == pytest.approx(0.0596, abs=5e-4)


def test_physical_sampling_measures_what_the_engine_can_do():
    """With the engine's limits (the default) the published quality is not reached, and no
    coefficients could reach it (the high-power samples are convex in u): these are the
    measured figures, regression guards (see crates/eco-core/data/engines/README.md)."""
    r = fit_fuel_model(constrained=True)
    assert (r.samples, r.dropped) == (5620, 380)
    assert r.mean_abs_error_ml_s <= 0.418 and r.mean_abs_error_general_ml_s <= 0.236
    u = fit_fuel_model(constrained=False)
    assert u.mean_abs_error_ml_s == pytest.approx(0.3704, abs=1e-3)
    assert u.mean_abs_error_general_ml_s == pytest.approx(0.1549, abs=1e-3)
    assert u.rms_error_ml_s <= r.rms_error_ml_s


def test_gear_map_columns_and_gears_shift_up_with_speed():
    r = fit_fuel_model(constrained=True)
    g = r.gear_map
    assert {len(x) for x in g.values()} == {r.samples}
    assert set(np.unique(g["gear"])) <= set(range(1, 8))
    np.testing.assert_allclose(g["fitted_ml_s"], r.rate(g["v"], g["u"]), rtol=1e-9, atol=1e-12)
    # At each sampled acceleration up to 1.5 m/s^2, the chosen gear never shifts down as the
    # speed rises. (Above, u = a + k1 v^2 + k2 grows with v and the higher gear can leave the
    # full-load curve: at a = 1.68 m/s^2, 4th drops out at 22.8 m/s and 3rd serves; the Rust
    # test checks monotonicity at constant u.)
    for a in np.unique(g["a"]):
        if a > 1.5:
            continue
        m = g["a"] == a
        order = np.argsort(g["v"][m])
        assert np.all(np.diff(g["gear"][m][order]) >= 0), a


def test_python_bad_input_is_typed():
    with pytest.raises(ecotraj.InvalidParameterError):
        fit_fuel_model(MAP)  # a map without its curve
    with pytest.raises(ecotraj.UnknownNameError):
        fit_fuel_model(sampling="bogus")
    with pytest.raises(ecotraj.InvalidParameterError):
        fit_fuel_model(speed_points=0)
    with pytest.raises(ecotraj.DataError):
        fit_fuel_model(ROOT / "absent.csv", CURVE)


# --- a fitted model as a vehicle's fuel model -------------------------------------------------


def test_fuel_model_round_trip_cli(tmp_path):
    """fit -> MODEL.json -> simulate --fuel-model: the run uses the fitted model (its fuel
    differs from the preset's and equals a run with a Vehicle built from the coefficients)."""
    model = tmp_path / "MODEL.json"
    assert run_cli("fit", "--constrained", "--out", str(model)).returncode == 0
    window = ["--vehicle", "truck", "--cycle", "HWFET", "--road", "steep", "--start", "100", "--end", "140"]
    p = run_cli("simulate", *window, "--fuel-model", str(model), "--json")
    assert p.returncode == 0, p.stderr
    fitted = json.loads(p.stdout)
    preset = json.loads(run_cli("simulate", *window, "--json").stdout)
    assert fitted["ego"]["fuel_ml"] != pytest.approx(preset["ego"]["fuel_ml"], rel=1e-3)
    m = json.loads(model.read_text())
    own = ecotraj.Vehicle.preset("truck", fuel_o=m["o"], fuel_c=m["c"], idle_rate=m["idle_rate"])
    direct = ecotraj.simulate(own, **{k: v for k, v in SHORT.items() if k != "vehicle"})
    assert fitted["ego"]["fuel_ml"] == pytest.approx(direct.summary["ego"]["fuel_ml"], rel=1e-12)
    assert fitted["leader"]["fuel_ml"] == pytest.approx(direct.summary["leader"]["fuel_ml"], rel=1e-12)
    # A bad model file: exit 2, one line naming it.
    bad = tmp_path / "bad.json"
    bad.write_text('{"o": [1, 2], "c": [0, 0, 0], "idle_rate": 0.05}')
    line = one_line_error(run_cli("simulate", *window, "--fuel-model", str(bad)))
    assert "bad.json" in line


def test_fuel_model_in_python_takes_a_path_a_result_or_a_dict(tmp_path):
    r = fit_fuel_model(constrained=True)
    path = tmp_path / "MODEL.json"
    r.save(path)
    assert load_fuel_model(path) == r.fuel_model()
    runs = [ecotraj.simulate(**SHORT, fuel_model=m) for m in (path, r, r.fuel_model())]
    fuels = {x.summary["ego"]["fuel_ml"] for x in runs}
    assert len(fuels) == 1
    assert runs[0].vehicle.fuel_o == pytest.approx(r.o)
    baseline = ecotraj.simulate(**SHORT)
    assert baseline.summary["ego"]["fuel_ml"] not in fuels
    v = with_fuel_model(ecotraj.Vehicle.truck(), r)
    assert v.fuel_c == pytest.approx(r.c) and v.mass == ecotraj.Vehicle.truck().mass
    assert r.vehicle("truck").fuel_o == pytest.approx(r.o)
    with pytest.raises(ecotraj.InvalidParameterError):
        ecotraj.simulate(**SHORT, fuel_model={"o": [0] * 5})
    with pytest.raises(ecotraj.InvalidParameterError):
        ecotraj.simulate(**SHORT, fuel_model=3.5)


def test_plot_draws_fig2(tmp_path):
    r = fit_fuel_model(constrained=True, sampling="paper-code")
    fig = plot_fit(r, tmp_path / "f.png")
    assert fig is not None and (tmp_path / "f.png").stat().st_size > 20_000
