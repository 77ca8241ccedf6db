"""What the subcommands share: a parser whose errors are one line, the scenario flags, and
output helpers."""

from __future__ import annotations

import argparse
import sys
from typing import Any, NoReturn

from .. import _core


def fail(message: str) -> int:
    """Prints a one-line error on stderr; returns the bad-input exit code (2)."""
    line = " ".join(str(message).split())
    print(f"ecotraj: error: {line}", file=sys.stderr)
    return 2


class Parser(argparse.ArgumentParser):
    """An ArgumentParser whose errors are a single line on stderr (exit code 2)."""

    def error(self, message: str) -> NoReturn:
        """Prints the error as one line on stderr and exits with code 2."""
        line = " ".join(message.split())
        self.exit(2, f"{self.prog}: error: {line} (see {self.prog} --help)\n")


FORECAST_HELP = ("how the leader is predicted: constant-speed, constant-acceleration (default), "
                 "decaying-acceleration[:T] (T s, default 2), preview (the recorded leader's future: non-causal), "
                 "learned (fitted on the tuning cycles other than the one run)")
TERMINAL_COST_HELP = ("cost of the plan's end state beyond the horizon: none, energy-credit[:SCALE] "
                      "(the fuel value of the end state's kinetic and potential energy, credited; scale default 1), "
                      "end-speed:WEIGHT (quadratic around the forecast's end speed); default: the preset's own "
                      "(sqp and nlp: energy-credit:0.5)")

TRACKING_FADE_HELP = ("forecast fade (s): the speed-tracking weight of the stage t s ahead is w1 exp(-t / S), "
                      "trusting the leader's forecast less the further ahead it lies; default: none (w1 on every stage)")


def comma_list(kind: str, cast: Any = str) -> Any:
    """An argparse type: a comma-separated list of `kind`, each item cast."""
    def parse(text: str) -> list:
        items = [t.strip() for t in text.split(",") if t.strip()]
        if not items:
            raise argparse.ArgumentTypeError(f"empty list of {kind}")
        try:
            return [cast(t) for t in items]
        except ValueError:
            raise argparse.ArgumentTypeError(f"invalid list of {kind}: {text!r}") from None
    return parse


def add_json_flag(g: argparse._ActionsContainer, what: str = "") -> None:
    """``--json``, the same flag in every subcommand that prints a result: one JSON object on
    stdout (``what`` names it, if the object is one part of the result)."""
    g.add_argument("--json", action="store_true", help=f"print exactly one JSON object{what} on stdout")


def add_forecast_arguments(g: argparse._ActionsContainer, terminal_cost_scope: str = "") -> None:
    """``--forecast`` and ``--terminal-cost``, with ``terminal_cost_scope``
    appended to the latter's help where it applies to part of the output only."""
    g.add_argument("--forecast", metavar="NAME", help=FORECAST_HELP)
    g.add_argument("--terminal-cost", dest="terminal_cost", metavar="NAME", help=TERMINAL_COST_HELP + terminal_cost_scope)


def add_tracking_fade_argument(g: argparse._ActionsContainer) -> None:
    """``--tracking-fade``: the forecast fade of the speed-tracking weight."""
    g.add_argument("--tracking-fade", dest="tracking_fade", type=float, metavar="S", help=TRACKING_FADE_HELP)


def add_planner_arguments(g: argparse._ActionsContainer) -> None:
    """The flags of the subcommands that drive one planner on scenarios of their own (safety,
    sumo): vehicle, horizon and settings preset."""
    g.add_argument("--vehicle", default="truck", metavar="{sedan,truck}|PATH.json", help="vehicle (default: truck)")
    g.add_argument("--horizon", type=float, default=5.0, metavar="S", help="planning horizon (s) (default: 5)")
    g.add_argument("--preset", metavar="NAME", help="settings preset (default: the planner's)")


def add_window_arguments(p: argparse.ArgumentParser) -> argparse._ArgumentGroup:
    """The scenario flags of the subcommands that study one window (gap, optimum): vehicle,
    cycle, road, window and step; returns the group, for the subcommand's own."""
    g = p.add_argument_group("scenario")
    g.add_argument("--vehicle", default="truck", metavar="{sedan,truck}|PATH.json", help="vehicle (default: truck)")
    g.add_argument("--cycle", default="HWFET", metavar="NAME|PATH.csv", help="cycle (default: HWFET)")
    g.add_argument("--road", default="flat", metavar="{flat,rolling,steep}|PATH.csv", help="road (default: flat)")
    g.add_argument("--start", type=float, metavar="S", help="window start (default: the paper's)")
    g.add_argument("--end", type=float, metavar="S", help="window end (default: the paper's)")
    g.add_argument("--dt", type=float, default=0.1, metavar="S", help="step length (s) (default: 0.1)")
    return g


SCENARIO_KEYWORDS = ("vehicle", "cycle", "road", "horizon", "dt", "slope_prediction", "start", "end", "preset", "w1",
                     "w2", "w3", "d_min", "d_max", "forecast", "terminal_cost", "tracking_fade")


def add_scenario_arguments(p: argparse.ArgumentParser) -> None:
    """The flags that pick a scenario: vehicle, cycle, road, window, horizon, settings."""
    g = p.add_argument_group("scenario")
    g.add_argument(
        "--vehicle",
        default="truck",
        metavar="{sedan,truck,bev-sedan,bev-van}|PATH.json",
        help="vehicle preset, or a JSON file of parameters ({\"base\": \"truck\", \"mass\": 5000, ...}) (default: truck)",
    )
    g.add_argument(
        "--cycle",
        default="HWFET",
        metavar="NAME|PATH.csv",
        help="bundled cycle (HWFET, INDIA_HWY, INDIA_URBAN, MANHATTAN, NYCC, NYCTRUCK) or a CSV with "
        "time_s and speed_mph or speed_m_s (default: HWFET)",
    )
    g.add_argument(
        "--road",
        default="flat",
        metavar="{flat,rolling,steep}|PATH.csv",
        help="road profile, or a CSV with distance_m and grade_rad or elevation_m (default: flat)",
    )
    g.add_argument("--horizon", type=float, default=5.0, metavar="S", help="planning horizon (s) (default: 5)")
    g.add_argument("--dt", type=float, default=0.1, metavar="S", help="step and stage length (s) (default: 0.1)")
    g.add_argument(
        "--no-slope-prediction",
        dest="slope_prediction",
        action="store_false",
        help="use the current grade over the whole horizon (the paper's 'F' agents)",
    )
    g.add_argument("--start", type=float, metavar="S", help="window start, s of cycle time (default: the paper's for a bundled cycle, else the cycle's start)")
    g.add_argument("--end", type=float, metavar="S", help="window end, s of cycle time (default: the paper's for a bundled cycle, else the cycle's end)")
    s = p.add_argument_group("controller settings (default: the planner's preset)")
    s.add_argument("--preset", metavar="NAME", help=f"settings preset: {', '.join(_core.preset_names())}")
    s.add_argument("--w1", type=float, help="speed-tracking weight")
    s.add_argument("--w2", type=float, help="acceleration and brake weight")
    s.add_argument("--w3", type=float, help="fuel weight (ignored by qp)")
    s.add_argument("--d-min", dest="d_min", type=float, metavar="M", help="lower side of the gap band (m)")
    s.add_argument("--d-max", dest="d_max", type=float, metavar="M", help="upper side of the gap band (m)")
    add_forecast_arguments(s)
    add_tracking_fade_argument(s)


def scenario_kwargs(args: argparse.Namespace) -> dict[str, Any]:
    """The ``ecotraj.simulate`` keywords of the scenario flags (each flag's dest is the keyword)."""
    return {k: getattr(args, k) for k in SCENARIO_KEYWORDS}


def progress_bar(enabled: bool, desc: str):
    """A tqdm progress callback for ``ecotraj.simulate`` (or None), and a closer."""
    if not enabled:
        return None, lambda: None
    from tqdm import tqdm

    bar = tqdm(total=0, desc=desc, unit="step", file=sys.stderr, leave=False)

    def update(step: int, steps: int) -> None:
        if bar.total != steps:
            bar.total = steps
        bar.n = step
        bar.refresh()

    return update, bar.close


def prepare_outputs(files: dict[str, Any], folders: dict[str, Any] = {}, *, plot: bool = False) -> None:  # noqa: B006
    """Checks every output before a long run starts, so that a run never ends in a path it
    cannot write: the folder of each file in ``files`` (flag -> path or None) and each folder
    in ``folders`` is created if missing, and must be writable; a file path must not be a
    folder. With ``plot``, the extra that draws figures must be installed.

    Raises:
        InvalidParameterError: an output cannot be written (names the flag and the path).
        MissingExtraError: ``plot`` and matplotlib is not installed.
    """
    import os

    from ecotraj import InvalidParameterError

    def bad(flag: str, path: str, why: str) -> InvalidParameterError:
        return InvalidParameterError(f"cannot write {flag} {path}: {why}")

    todo = [(flag, os.fspath(p), False) for flag, p in files.items() if p is not None]
    todo += [(flag, os.fspath(p), True) for flag, p in folders.items() if p is not None]
    for flag, path, is_folder in todo:
        if not is_folder and os.path.isdir(path):
            raise bad(flag, path, "it is a folder")
        folder = path if is_folder else (os.path.dirname(path) or ".")
        try:
            os.makedirs(folder, exist_ok=True)
        except OSError as e:
            raise bad(flag, path, f"cannot create the folder {folder} ({e.strerror or e})") from None
        if not os.access(folder, os.W_OK | os.X_OK):
            raise bad(flag, path, f"the folder {folder} is not writable")
        if not is_folder and os.path.exists(path) and not os.access(path, os.W_OK):
            raise bad(flag, path, "the file is not writable")
    if plot:
        from ecotraj.extras import require

        require("plot", "--plot")
