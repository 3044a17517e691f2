"""``huminitive`` command line: one subcommand per analysis, each with ``--help``.

Each subcommand lives next to the code it runs and contributes a ``register(subparsers)``
function; this module only assembles them.
"""

from __future__ import annotations

import argparse
import sys
from typing import Callable, Sequence

from huminitive_env import __version__


def _registrars() -> list[Callable[[argparse._SubParsersAction], None]]:
    from huminitive_env import cli_arm, cli_env, fleet
    from huminitive_env.bondgraph import cli as bondgraph_cli

    return [cli_env.register, cli_arm.register, bondgraph_cli.register, fleet.register]


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="huminitive",
        description="Huminitive arm and soft gripper: simulations and the paper's analyses.",
    )
    parser.add_argument("--version", action="version", version=f"huminitive-env {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    for register in _registrars():
        register(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except (ValueError, OSError) as exc:  # user errors (bad values, paths): one clear line, no traceback
        print(f"huminitive {args.command}: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
