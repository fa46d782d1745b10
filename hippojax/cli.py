"""The ``hippojax`` command.

Each subcommand lives in its own module, which provides ``add_arguments(parser)`` and
``run(args) -> int``. Only the chosen subcommand's module is imported, so ``hippojax
--help`` stays fast and a part whose optional dependency is missing cannot break the rest.
"""

from __future__ import annotations

import argparse
import importlib
import sys

# name -> (module, one-line help)
_COMMANDS: dict[str, tuple[str, str]] = {
    "demo": ("hippojax._demo", "the default run: simulate, summarise, write the run"),
    "bench": ("hippojax.bench", "throughput benchmarks: prints a table, writes JSON"),
    "view": ("hippojax.viz.cli", "open a run (MCAP) in the browser viewer"),
    "log": ("hippojax.log.cli", "MCAP log tools: info, salvage a file cut short"),
}


def _parser(command: str | None) -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="hippojax", description="Differentiable, batched simulation and control of underwater vehicles.")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name, (module, help_text) in _COMMANDS.items():
        p = sub.add_parser(name, help=help_text)
        p.set_defaults(_module=module)
        if name == command:  # only the chosen subcommand's module is imported
            importlib.import_module(module).add_arguments(p)
    return parser


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    command = next((a for a in argv if not a.startswith("-")), None)
    parser = _parser(command if command in _COMMANDS else None)
    args = parser.parse_args(argv)
    if args.command is None:
        parser.print_help()
        return 0
    try:
        return int(importlib.import_module(args._module).run(args) or 0)
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
