"""Every command's --help runs and names the command: each `python -m warp_quad.<name>` module, found on disk (a
top-level module with a `__main__` block, or a package with `__main__.py`), and each `bench` subcommand.

Run in this process through runpy (what `python -m` does), so the suite does not pay a Python start per command.
"""

import ast
import runpy
import sys
import warnings
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parent.parent / "warp_quad"


def has_main_block(path: Path) -> bool:
    for node in ast.parse(path.read_text(encoding="utf-8")).body:
        if isinstance(node, ast.If) and "__main__" in ast.unparse(node.test) and "__name__" in ast.unparse(node.test):
            return True
    return False


def command_modules() -> list[str]:
    modules = [
        f"warp_quad.{p.stem}" for p in sorted(PACKAGE.glob("*.py")) if p.stem != "__init__" and has_main_block(p)
    ]
    modules += [f"warp_quad.{p.parent.name}" for p in sorted(PACKAGE.glob("*/__main__.py"))]
    return modules


def bench_subcommands() -> list[str]:
    from warp_quad.bench import SUBCOMMANDS

    return list(SUBCOMMANDS)


def run_help(module: str, argv: list[str], capsys) -> str:
    old_argv = sys.argv
    sys.argv = [module, *argv]
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)  # runpy: "found in sys.modules" for imported modules
            with pytest.raises(SystemExit) as exit_info:
                runpy.run_module(module, run_name="__main__", alter_sys=True)
    finally:
        sys.argv = old_argv
    out = capsys.readouterr().out
    assert exit_info.value.code in (0, None), f"{module} {' '.join(argv)} exited with {exit_info.value.code}"
    return out


def test_commands_are_discovered():
    found = command_modules()
    assert {
        "warp_quad.train",
        "warp_quad.evaluate",
        "warp_quad.report",
        "warp_quad.export_usd",
        "warp_quad.bench",
    } <= set(found)
    assert {"rmp", "env", "train"} <= set(bench_subcommands())


@pytest.mark.parametrize("module", command_modules())
def test_help_runs(module, capsys):
    out = run_help(module, ["--help"], capsys)
    assert out.startswith("usage: ") and f"python -m {module}" in out


@pytest.mark.parametrize("subcommand", bench_subcommands())
def test_bench_subcommand_help_runs(subcommand, capsys):
    out = run_help("warp_quad.bench", [subcommand, "--help"], capsys)
    assert out.startswith(f"usage: python -m warp_quad.bench {subcommand}") and "--device" in out
