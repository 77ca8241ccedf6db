"""The bundled SUMO scenarios, generated in code: plain nodes and edges XML (with the elevation
in the nodes' z), ``netconvert`` from the ``eclipse-sumo`` package into a network, a route
file with seeded traffic flows and the ego, and a ``.sumocfg`` tying them together.

- ``highway-hills``: 10 km of two-lane motorway (25 m/s) over a rolling elevation profile
  (three sine waves sampled every 250 m: about 35 m of relief, grades up to 9.6 %), two
  on-ramps whose traffic merges in front of the ego (cut-ins), 1100 vehicles/h on the main
  road.
- ``arterial-lights``: 3 km of two-lane urban arterial (13.9 m/s) with 6 signalised
  intersections every 450 m (SUMO's static programmes, 90 s cycles) and cross traffic.

The ego is vehicle ``ego`` of type ``ego`` (a 7.5 t rigid truck, the vehicle class of the
``truck`` preset), departing at ``EGO_DEPART`` s behind the traffic already on the road.
"""

from __future__ import annotations

import math
import os
import subprocess
from dataclasses import dataclass
from typing import Callable

from ecotraj._core import EcoError

#: When the ego departs (s): traffic has filled the first kilometres by then.
EGO_DEPART = 30.0


@dataclass(frozen=True)
class Scenario:
    """A bundled scenario: its name, what it is and how long its traffic runs (s)."""

    name: str
    description: str
    duration_s: float
    write: Callable[[str], None]


def _xml(path: str, root: str, rows: list) -> None:
    with open(path, "w", encoding="utf-8") as f:
        f.write(f"<{root}>\n")
        for r in rows:
            f.write(f"    {r}\n")
        f.write(f"</{root}>\n")


def _ego_types() -> list:
    """The ego's vehicle types: SUMO's Krauss model, and IDM (the ``idm`` driver); both with
    the truck's limits (2 m/s^2 up, 3 m/s^2 comfort and 5 m/s^2 emergency braking, 27 m/s)
    and its HBEFA class."""
    common = ('vClass="truck" length="7.1" minGap="2.5" accel="2.0" decel="3.0" emergencyDecel="5.0" '
              'maxSpeed="27.0" speedFactor="1.0" emissionClass="HBEFA4/RT_le7.5t_Euro-VI_A-C"')
    return [f'<vType id="ego" {common}/>', f'<vType id="ego_idm" carFollowModel="IDM" {common}/>']


def _ego_vehicle() -> str:
    # After the flows: SUMO loads a route file's departures in order.
    return f'<vehicle id="ego" type="ego" route="main" depart="{EGO_DEPART:g}" departLane="0" departSpeed="max"/>'


def _elevation(x: float) -> float:
    """The highway's elevation (m) at x (m): three sine waves."""
    return 30.0 * math.sin(2 * math.pi * x / 4000.0) + 8.0 * math.sin(2 * math.pi * x / 1300.0 + 1.0) \
        + 3.0 * math.sin(2 * math.pi * x / 600.0)


def _write_highway(folder: str) -> None:
    length, step = 10_000.0, 250.0
    xs = [i * step for i in range(int(length / step) + 1)]
    ramps = {3000.0: "r1", 6500.0: "r2"}
    nodes = [f'<node id="m{int(x)}" x="{x:.1f}" y="0" z="{_elevation(x):.3f}" type="priority"/>' for x in xs]
    edges = []
    for a, b in zip(xs, xs[1:]):
        edges.append(f'<edge id="e{int(a)}" from="m{int(a)}" to="m{int(b)}" numLanes="2" speed="25.0" priority="3"/>')
    for x, r in ramps.items():
        nodes.append(f'<node id="{r}s" x="{x - 600:.1f}" y="-120" z="{_elevation(x - 600):.3f}" type="priority"/>')
        edges.append(f'<edge id="{r}" from="{r}s" to="m{int(x)}" numLanes="1" speed="22.0" priority="1"/>')
    _xml(os.path.join(folder, "net.nod.xml"), "nodes", nodes)
    _xml(os.path.join(folder, "net.edg.xml"), "edges", edges)
    main = " ".join(f"e{int(a)}" for a in xs[:-1])
    routes = _ego_types() + [
        '<vType id="car" vClass="passenger" speedDev="0.1" sigma="0" emissionClass="HBEFA4/PC_petrol_Euro-6ab"/>',
        '<vType id="lorry" vClass="truck" speedDev="0.05" sigma="0" maxSpeed="25.0"/>',
        f'<route id="main" edges="{main}"/>',
    ]
    for x, r in ramps.items():
        rest = " ".join(f"e{int(a)}" for a in xs[:-1] if a >= x)
        routes.append(f'<route id="{r}" edges="{r} {rest}"/>')
    routes += [
        '<flow id="cars" type="car" route="main" begin="0" end="900" vehsPerHour="900" departLane="random" departSpeed="max"/>',
        '<flow id="lorries" type="lorry" route="main" begin="0" end="900" vehsPerHour="200" departLane="0" departSpeed="max"/>',
    ]
    for r in ramps.values():
        routes.append(f'<flow id="{r}_cars" type="car" route="{r}" begin="0" end="900" vehsPerHour="300" departSpeed="max"/>')
    routes.append(_ego_vehicle())
    _write_routes_and_config(folder, routes, duration=900.0)


def _write_arterial(folder: str) -> None:
    spacing, lights = 450.0, 6
    xs = [0.0] + [300.0 + i * spacing for i in range(lights)] + [3000.0]
    nodes, edges = [], []
    for i, x in enumerate(xs):
        kind = "traffic_light" if 0 < i < len(xs) - 1 else "priority"
        nodes.append(f'<node id="a{i}" x="{x:.1f}" y="0" z="0" type="{kind}"/>')
    for i, (a, b) in enumerate(zip(xs, xs[1:])):
        edges.append(f'<edge id="a{i}" from="a{i}" to="a{i + 1}" numLanes="2" speed="13.89" priority="2"/>')
    cross = []
    for i in range(1, len(xs) - 1):
        x = xs[i]
        nodes += [f'<node id="s{i}" x="{x:.1f}" y="-200" z="0"/>', f'<node id="n{i}" x="{x:.1f}" y="200" z="0"/>']
        edges += [f'<edge id="s{i}" from="s{i}" to="a{i}" numLanes="1" speed="13.89" priority="1"/>',
                  f'<edge id="n{i}" from="a{i}" to="n{i}" numLanes="1" speed="13.89" priority="1"/>']
        cross.append(i)
    _xml(os.path.join(folder, "net.nod.xml"), "nodes", nodes)
    _xml(os.path.join(folder, "net.edg.xml"), "edges", edges)
    main = " ".join(f"a{i}" for i in range(len(xs) - 1))
    routes = _ego_types() + [
        '<vType id="car" vClass="passenger" speedDev="0.1" sigma="0" emissionClass="HBEFA4/PC_petrol_Euro-6ab"/>',
        f'<route id="main" edges="{main}"/>',
    ]
    for i in cross:
        routes.append(f'<route id="x{i}" edges="s{i} n{i}"/>')
    routes.append('<flow id="cars" type="car" route="main" begin="0" end="900" vehsPerHour="500" departLane="random" departSpeed="max"/>')
    for i in cross:
        routes.append(f'<flow id="x{i}" type="car" route="x{i}" begin="0" end="900" vehsPerHour="150" departSpeed="max"/>')
    routes.append(_ego_vehicle())
    _write_routes_and_config(folder, routes, duration=900.0, netconvert_extra=("--tls.cycle.time", "90"))


def _write_routes_and_config(folder: str, routes: list, *, duration: float, netconvert_extra: tuple = ()) -> None:
    _xml(os.path.join(folder, "routes.rou.xml"), "routes", routes)
    netconvert(folder, list(netconvert_extra))
    with open(os.path.join(folder, "scenario.sumocfg"), "w", encoding="utf-8") as f:
        f.write(
            "<configuration>\n"
            '    <input><net-file value="net.net.xml"/><route-files value="routes.rou.xml"/></input>\n'
            f'    <time><begin value="0"/><end value="{duration:g}"/></time>\n'
            "</configuration>\n"
        )


def netconvert(folder: str, extra: list) -> None:
    """Builds ``net.net.xml`` from the plain nodes and edges of ``folder`` with the
    ``netconvert`` of the installed ``eclipse-sumo``."""
    from ecotraj.sumo.runtime import sumo_home

    exe = os.path.join(sumo_home(), "bin", "netconvert")
    cmd = [exe, "-n", "net.nod.xml", "-e", "net.edg.xml", "-o", "net.net.xml", "--no-turnarounds", "true",
           "--offset.disable-normalization", "true", "--no-warnings", "true", *extra]
    done = subprocess.run(cmd, cwd=folder, capture_output=True, text=True, check=False)
    if done.returncode != 0:
        lines = (done.stderr or done.stdout).strip().splitlines()
        raise EcoError(f"netconvert failed on the scenario: {lines[-1] if lines else done.returncode}")


SCENARIOS = {
    s.name: s
    for s in (
        Scenario("highway-hills", "10 km two-lane motorway over hills, on-ramps with cut-ins, 1100 veh/h", 900.0,
                 _write_highway),
        Scenario("arterial-lights", "3 km two-lane arterial, 6 signalised intersections, cross traffic", 900.0,
                 _write_arterial),
    )
}


def write_scenario(name: str, folder: str) -> str:
    """Writes the bundled scenario ``name`` into ``folder``; returns its ``.sumocfg``."""
    from ecotraj._core import UnknownNameError

    if name not in SCENARIOS:
        err = UnknownNameError(f"unknown scenario `{name}` (known: {', '.join(SCENARIOS)})")
        err.kind, err.name, err.known = "scenario", name, ", ".join(SCENARIOS)
        raise err
    SCENARIOS[name].write(folder)
    return os.path.join(folder, "scenario.sumocfg")
