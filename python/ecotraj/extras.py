"""Optional dependencies, installed as pip extras (``pip install 'ecotraj[nlp]'``).

The core (planners, closed loop, metrics, fit, command line) needs only numpy and tqdm. The
features below import their package on first use; a missing one raises
:class:`MissingExtraError`, which names the extra that installs it.
"""

from __future__ import annotations

import importlib
from types import ModuleType

from ecotraj._core import EcoError

#: The importable module behind each extra and what needs it (one place for the extras'
#: names; pyproject.toml lists the same extras with version bounds).
EXTRAS: dict[str, tuple[str, str]] = {
    "nlp": ("casadi", "the CasADi/IPOPT reference planner and optimum"),
    "dask": ("distributed", "sweeps on a Dask cluster"),
    "plot": ("matplotlib", "figures"),
    "pandas": ("pandas", "results as data frames"),
    "fastsim": ("fastsim", "the FASTSim scorers"),
    "sumo": ("sumo", "SUMO's emission models"),
}


class MissingExtraError(EcoError):
    """A feature needs an optional dependency that is not installed.

    Attributes: ``extra`` (the pip extra that installs it, e.g. ``"nlp"``) and ``module``
    (the missing module). ``what`` names the feature in the message, which also gives the
    ``pip install`` command."""

    extra: str
    module: str

    def __init__(self, extra: str, module: str, what: str) -> None:
        super().__init__(f"{what} needs the extra `{extra}`: pip install 'ecotraj[{extra}]' (module `{module}` is not installed)")
        self.extra = extra
        self.module = module


def require(extra: str, what: str) -> ModuleType:
    """Imports the module behind ``extra`` and returns it.

    Args:
        extra: a key of :data:`EXTRAS`.
        what: the feature that needs it, for the message (e.g. "planner `nlp`").

    Raises:
        MissingExtraError: the module is not installed.
    """
    module = EXTRAS[extra][0]
    try:
        return importlib.import_module(module)
    except ModuleNotFoundError as e:
        if e.name is not None and e.name.split(".")[0] != module:
            raise
        raise MissingExtraError(extra, module, what) from None
