"""The elevation and grade along a vehicle's route, from the network's lane shapes with z
(sumolib): the first lane of every edge of the route and the internal (junction) lane that
joins it to the next, laid end to end. Distances are SUMO's lane lengths (a shape's points
are placed at its length over its geometric length), so that they match SUMO's odometer."""

from __future__ import annotations

from typing import Any

import numpy as np

from ecotraj._core import Road


def _lane_points(lane: Any, offset: float) -> tuple:
    pts = lane.getShape3D()
    xy = np.asarray([(p[0], p[1]) for p in pts], dtype=float)
    z = np.asarray([p[2] for p in pts], dtype=float)
    seg = np.hypot(np.diff(xy[:, 0]), np.diff(xy[:, 1]))
    geometric = float(np.sum(seg))
    scale = lane.getLength() / geometric if geometric > 0 else 1.0
    d = offset + np.concatenate([[0.0], np.cumsum(seg)]) * scale
    return d, z


class RouteProfile:
    """Elevation (m) and grade (rad) along a route, by route position s (m)."""

    def __init__(self, distance: np.ndarray, elevation: np.ndarray, name: str = "sumo-route") -> None:
        self.road = Road.from_elevation(distance, elevation, name)
        self.length_m = float(distance[-1])

    def grade(self, s: float) -> float:
        return float(self.road.grade(float(s)))

    def elevation(self, s: float) -> float:
        return float(self.road.elevation(float(s)))

    @classmethod
    def of_route(cls, net: Any, edges: list) -> "RouteProfile":
        dist: list = []
        elev: list = []
        offset = 0.0

        def add(lane: Any) -> float:
            d, z = _lane_points(lane, offset)
            for x, h in zip(d, z):
                if not dist or x > dist[-1] + 1e-6:
                    dist.append(float(x))
                    elev.append(float(h))
            return offset + lane.getLength()

        for k, eid in enumerate(edges):
            edge = net.getEdge(eid)
            offset = add(edge.getLanes()[0])
            if k + 1 < len(edges):
                conns = edge.getConnections(net.getEdge(edges[k + 1]))
                via = conns[0].getViaLaneID() if conns else ""
                if via:
                    offset = add(net.getLane(via))
        if len(dist) < 2:
            dist, elev = [0.0, max(offset, 1.0)], [0.0, 0.0]
        return cls(np.asarray(dist), np.asarray(elev))

    @classmethod
    def of_vehicle(cls, traci: Any, vehicle: str, net_file: str) -> "RouteProfile":
        """The profile of ``vehicle``'s route in the network ``net_file``."""
        from ecotraj.sumo.runtime import sumolib

        net = sumolib().net.readNet(net_file, withInternal=True)
        return cls.of_route(net, list(traci.vehicle.getRoute(vehicle)))

