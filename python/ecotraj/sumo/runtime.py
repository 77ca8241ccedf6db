"""Finding SUMO: the ``eclipse-sumo`` package's binaries (``SUMO_HOME``) and the in-process
``libsumo`` (``traci`` over a socket as the fallback), all from the ``sumo`` extra."""

from __future__ import annotations

import importlib
import os
from types import ModuleType

from ecotraj.extras import MissingExtraError


def sumo_home() -> str:
    """The installed ``eclipse-sumo``'s SUMO_HOME."""
    try:
        sumo = importlib.import_module("sumo")
    except ModuleNotFoundError:
        raise MissingExtraError("sumo", "sumo", "SUMO co-simulation") from None
    return str(sumo.SUMO_HOME)


def binary(name: str = "sumo") -> str:
    """A SUMO executable (``sumo``, ``netconvert``) of the installed ``eclipse-sumo``."""
    exe = os.path.join(sumo_home(), "bin", name)
    if not os.path.isfile(exe):
        raise MissingExtraError("sumo", "eclipse-sumo", f"SUMO co-simulation (no {exe})")
    return exe


def connection() -> tuple[ModuleType, str]:
    """``libsumo`` (SUMO in this process) or, without it, ``traci`` (SUMO in a child process
    over a local socket); with its name."""
    for name in ("libsumo", "traci"):
        try:
            return importlib.import_module(name), name
        except ImportError:
            continue
    raise MissingExtraError("sumo", "libsumo", "SUMO co-simulation")


def sumolib() -> ModuleType:
    """SUMO's Python network library."""
    try:
        return importlib.import_module("sumolib")
    except ModuleNotFoundError:
        raise MissingExtraError("sumo", "sumolib", "SUMO co-simulation") from None
