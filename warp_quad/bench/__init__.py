"""Throughput benchmarks: `python -m warp_quad.bench <subcommand> ...`.

Each subcommand lives in its own module, registered in SUBCOMMANDS, which provides
`add_arguments(parser: argparse.ArgumentParser) -> None` and `main(args: argparse.Namespace) -> int`
(and a module docstring, whose first line is the subcommand's help). Only the chosen module is imported.
"""

from __future__ import annotations

import argparse
import importlib
import sys

SUBCOMMANDS = {
    "rmp": ("warp_quad.bench.rmp", "legs/s of the RMP kernels (Warp) against the batched torch reference"),
    "env": ("warp_quad.bench.env", "env-steps/s of our environment against a bare Newton SolverMuJoCo loop"),
    "soak": ("warp_quad.bench.soak", "the environment under extreme, NaN/inf and end-of-range inputs for a given time"),
    "train": ("warp_quad.bench.train", "end-to-end training samples/s of ours, mappo and ppo"),
    "profile": (
        "warp_quad.bench.profile",
        "where a control step's time goes: RMP, PD, physics, measurements, policy, PPO update",
    ),
}


def build_parser(command: str | None = None) -> argparse.ArgumentParser:
    """The parser; the arguments of `command` are added when it is given (imports only that module)."""
    parser = argparse.ArgumentParser(prog="python -m warp_quad.bench", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", metavar="{" + ",".join(SUBCOMMANDS) + "}")
    sub.required = True
    for name, (module_name, help_line) in SUBCOMMANDS.items():
        sub_parser = sub.add_parser(name, help=help_line, description=help_line)
        if name == command:
            importlib.import_module(module_name).add_arguments(sub_parser)
    return parser


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    command = next((a for a in argv if not a.startswith("-")), None)
    if command is not None and command not in SUBCOMMANDS:
        command = None  # argparse reports the unknown choice with the allowed names
    args = build_parser(command).parse_args(argv)
    try:
        return importlib.import_module(SUBCOMMANDS[args.command][0]).main(args)
    except SystemExit as stop:
        if not isinstance(stop.code, str):
            raise
        print(stop.code, file=sys.stderr)  # a subcommand's refusal of its input: one line, the usage error's status
        return 2
