"""The ``ecotraj`` command line. Each subcommand lives in its own module of this package, named
as the subcommand, which provides ``HELP`` (its line in ``ecotraj --help``), ``DESCRIPTION``,
``add_arguments(parser)`` and ``run(args) -> int``. To add one, write the module and list it
in ``SUBCOMMANDS``.

Exit codes: 0 success; 1 some runs or solves failed; 2 bad input (one line on stderr, no
traceback); 3 a sweep ended with runs not recorded (``ecotraj table``); 130 interrupted.
"""

from __future__ import annotations

import importlib
import sys
from typing import Optional, Sequence

from ecotraj.cli._common import Parser, fail

#: Subcommand modules, in the order ``ecotraj --help`` lists them.
SUBCOMMANDS = ("simulate", "score", "optimum", "gap", "table", "fit", "compare", "safety", "bench", "sumo")


def build_parser() -> Parser:
    """The ``ecotraj`` argument parser with every subcommand registered."""
    from ecotraj import __version__

    parser = Parser(
        prog="ecotraj",
        description="Energy-aware trajectory planning for an automated vehicle following a leader.",
    )
    parser.add_argument("--version", action="version", version=f"ecotraj {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    sub.required = True
    for name in SUBCOMMANDS:
        command = importlib.import_module(f"ecotraj.cli.{name}")
        p = sub.add_parser(name, help=command.HELP, description=command.DESCRIPTION)
        command.add_arguments(p)
        p.set_defaults(func=command.run)
    return parser


def main(argv: Optional[Sequence[str]] = None) -> int:
    """Entry point of the ``ecotraj`` console script."""
    from ecotraj import EcoError

    parser = build_parser()
    args = parser.parse_args(argv)
    args.argv = list(sys.argv[1:] if argv is None else argv)
    try:
        return int(args.func(args) or 0)
    except EcoError as e:
        return fail(str(e))
    except OSError as e:  # an output file that cannot be written
        where = f" {e.filename}" if getattr(e, "filename", None) else ""
        return fail(f"cannot write{where}: {e.strerror or e}")
    except KeyboardInterrupt:
        print("ecotraj: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
