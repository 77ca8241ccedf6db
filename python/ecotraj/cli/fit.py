"""``ecotraj fit``: fit the planners' fuel model F(v, u) from an engine map (Algorithm 1 and
least squares); print the coefficients and the error statistics, or one JSON object with
``--json``; optionally write MODEL.json (``--out``) and the paper's Fig. 2 (``--plot``).

Without ``--map`` the shipped truck engine is fitted; without ``--drivetrain`` the truck's
drivetrain and road load are used (``--show-drivetrain`` prints its TOML, a template) (a map of another engine
almost always needs its own drivetrain: the output says which one was used).

With ``--motor-map`` it fits a battery-electric vehicle's motor loss model k1..k5 instead
(``--out`` then writes the vehicle's ``electric.loss`` block).
"""

from __future__ import annotations

import argparse
import sys

from ecotraj.cli._common import add_json_flag


HELP = "fit the fuel model F(v, u) from an engine map"
DESCRIPTION = (
    "Fit F(v, u) = o0 + o1 v + ... + o4 v^4 + (c0 + c1 v + c2 v^2) u from an engine's BSFC map, "
    "its full-load curve and a drivetrain: pick the best gear for each sampled (v, u) (the paper's "
    "Algorithm 1), then least squares. Without --map: the shipped truck engine."
)


def add_arguments(p: argparse.ArgumentParser) -> None:
    i = p.add_argument_group("engine and drivetrain (default: the shipped truck)")
    i.add_argument("--map", metavar="MAP.csv", help="BSFC map, columns speed_rad_s,torque_nm,bsfc_g_per_kwh (a full grid)")
    i.add_argument("--max-torque", dest="max_torque", metavar="CURVE.csv",
                   help="full-load curve, columns speed_rad_s,max_torque_nm (required with --map)")
    i.add_argument("--drivetrain", metavar="D.toml",
                   help="gear ratios, final drive, efficiency, wheel radius, engine speed limits, fuel density, "
                   "idle rate, mass and road load (--show-drivetrain prints the truck's, a template) (default: the truck's)")
    i.add_argument("--show-drivetrain", dest="show_drivetrain", action="store_true",
                   help="print the truck's drivetrain TOML (every key, units in the names) and exit")
    i.add_argument("--motor-map", dest="motor_map", metavar="MOTOR.csv",
                   help="fit a battery-electric vehicle's motor loss model k1..k5 instead, from a motor map with the "
                   "columns speed_rad_s,torque_nm and loss_w or efficiency (--out writes the vehicle's electric.loss)")
    f = p.add_argument_group("fit")
    kind = f.add_mutually_exclusive_group()
    kind.add_argument("--constrained", dest="constrained", action="store_true", default=True,
                      help="every coefficient >= 0 and every fitted rate >= the idle rate (the paper's fit; default)")
    kind.add_argument("--unconstrained", dest="constrained", action="store_false",
                      help="plain least squares (coefficients may be negative, which the planners would then optimise)")
    f.add_argument("--sampling", choices=("physical", "paper-code"), default="physical",
                   help="physical: only operating points the engine can reach (default); paper-code: the samples "
                   "as the authors' code computed them (no engine limits), which reproduces the published fit quality")
    f.add_argument("--slip-clutch", dest="low_speed", action="store_const", const="slip-clutch", default="drop",
                   help="below the lowest gear's idle speed, let the clutch slip instead of dropping the samples")
    out = p.add_argument_group("output")
    add_json_flag(out)
    out.add_argument("--out", metavar="MODEL.json",
                     help="write the fitted model (o, c, idle_rate and how it was fitted) for simulate --fuel-model")
    out.add_argument("--plot", metavar="FIG.png", help="draw the fitted surface and the chosen gears (the paper's Fig. 2)")


def _fmt(x) -> str:
    return "n/a" if x is None else f"{x:.4f}"


def format_fit(r) -> str:
    """The text report of a :class:`ecotraj.fit.FitResult` ``r``: coefficients, idle rate and
    the fit's errors (ml/s), as ``ecotraj fit`` prints it."""
    s = r.summary()
    lines = [
        f"engine map   {s['map']}",
        f"full load    {s['max_torque']}",
        f"drivetrain   {s['drivetrain']}",
        f"fit          {'constrained (coefficients >= 0, F >= idle rate)' if r.constrained else 'unconstrained least squares'}, "
        f"{r.sampling} sampling",
        "",
        "F(v, u) = o0 + o1 v + o2 v^2 + o3 v^3 + o4 v^4 + (c0 + c1 v + c2 v^2) u   (ml/s; v m/s, u m/s^2)",
    ]
    lines += [f"  o{k} = {x: .8e}" for k, x in enumerate(r.o)]
    lines += [f"  c{k} = {x: .8e}" for k, x in enumerate(r.c)]
    lines += [
        f"  idle rate {r.idle_rate} ml/s (the simulated rate is max(F, idle))",
        "",
        f"samples                  {r.samples} ({r.dropped} dropped: no gear can serve them)",
        f"mean |error|             {_fmt(r.mean_abs_error_ml_s)} ml/s",
        f"mean |error|, general    {_fmt(r.mean_abs_error_general_ml_s)} ml/s "
        f"({r.general_samples} samples with 5 < v < 25 m/s, 0.1 < u < 1.0 m/s^2)",
        f"max |error|              {_fmt(r.max_abs_error_ml_s)} ml/s",
        f"rms error                {_fmt(r.rms_error_ml_s)} ml/s",
    ]
    return "\n".join(lines) + "\n"


def format_motor_fit(path: str, r: dict) -> str:
    """The text report of :func:`ecotraj.fit.fit_motor_loss`'s result ``r`` for the map ``path``."""
    lines = [
        f"motor map    {path}",
        "",
        "P_loss = k1 w + k2 w^2 + T^2 (k3 + k4 w + k5 w^2)   (W; w motor speed rad/s, T torque N m)",
    ]
    lines += [f"  {k} = {x: .8e}" for k, x in r["loss"].items()]
    lines += [
        "",
        f"points                   {r['points']}",
        f"rms error                {r['rms_error_w']:.1f} W",
        f"max |error|              {r['max_error_w']:.1f} W (the map's largest loss {r['max_loss_w']:.1f} W)",
    ]
    return "\n".join(lines) + "\n"


def _run_motor(args: argparse.Namespace) -> int:
    import json

    from ecotraj import InvalidParameterError
    from ecotraj.fit import fit_motor_loss

    for flag, given in (("--map", args.map), ("--max-torque", args.max_torque), ("--drivetrain", args.drivetrain),
                        ("--plot", args.plot)):
        if given:
            raise InvalidParameterError(f"--motor-map fits a motor's losses: {flag} does not apply")
    r = fit_motor_loss(args.motor_map)
    if args.out:
        with open(args.out, "w") as f:
            json.dump({"electric": {"loss": r["loss"]}}, f, indent=2)
            f.write("\n")
    if args.json:
        sys.stdout.write(json.dumps(r) + "\n")
    else:
        sys.stdout.write(format_motor_fit(args.motor_map, r))
        if args.out:
            sys.stdout.write(f"loss block written to {args.out}\n")
    return 0


def run(args: argparse.Namespace) -> int:
    """Runs ``ecotraj fit`` with the parsed ``args``: fits the model, prints its coefficients and
    errors, and writes ``--out`` (MODEL.json) and ``--plot``. Returns the exit code, 0. Bad input
    raises an :class:`ecotraj.EcoError` subclass, which :func:`ecotraj.cli.main` turns into one line
    on stderr and exit code 2.
    """
    from ecotraj import InvalidParameterError
    from ecotraj.fit import fit_fuel_model, summary_json

    if args.show_drivetrain:
        from ecotraj._core import truck_drivetrain_toml

        sys.stdout.write(truck_drivetrain_toml())
        return 0
    from ecotraj.cli._common import prepare_outputs

    prepare_outputs({"--out": args.out, "--plot": args.plot}, plot=bool(args.plot))
    if args.motor_map:
        return _run_motor(args)
    if args.map and not args.max_torque:
        raise InvalidParameterError("--map needs its full-load curve: give --max-torque CURVE.csv")
    if args.max_torque and not args.map:
        raise InvalidParameterError("--max-torque needs its engine map: give --map MAP.csv")
    r = fit_fuel_model(
        args.map,
        args.max_torque,
        args.drivetrain,
        constrained=args.constrained,
        sampling=args.sampling,
        low_speed=args.low_speed,
    )
    if args.out:
        r.save(args.out)
    if args.plot:
        from ecotraj.fit import plot_fit

        plot_fit(r, args.plot)
    if args.json:
        sys.stdout.write(summary_json(r) + "\n")
    else:
        sys.stdout.write(format_fit(r))
        for what, path in (("model", args.out), ("figure", args.plot)):
            if path:
                sys.stdout.write(f"{what} written to {path}\n")
    return 0
