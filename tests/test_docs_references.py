"""What the docs say can be followed: every `key=value` override example is accepted by the override parser, and
every repository file a doc, docstring or comment names exists in this repository.

Sources: README.md, docs/*.md, and the docstrings and comments of warp_quad/, tools/ and tests/.
"""

import ast
import io
import re
import subprocess
import tokenize
from pathlib import Path

import pytest

from warp_quad.env.config import EnvConfig
from warp_quad.learn.config import for_device, parse_overrides, update_from_dict
from warp_quad.utils.config import ConfigError, apply_overrides

REPO = Path(__file__).resolve().parent.parent
PACKAGE = REPO / "warp_quad"


def _top_level_names() -> set[str]:
    """Top-level names of the repository's own files: not what a user's commands made there (runs/, exports)."""
    try:
        listed = subprocess.run(["git", "ls-files"], cwd=REPO, capture_output=True, text=True, check=True).stdout
    except (OSError, subprocess.CalledProcessError):  # not a git checkout (an unpacked sdist)
        return {p.name for p in REPO.iterdir() if not p.name.startswith(".") and p.name != "runs"}
    return {line.split("/")[0] for line in listed.splitlines() if line}


TOP_LEVEL = _top_level_names()
SUBPACKAGES = {p.name for p in PACKAGE.iterdir() if p.is_dir() and (p / "__init__.py").exists()}
PACKAGE_FILES = {p.name for p in PACKAGE.rglob("*.py")}


def python_text(path: Path) -> str:
    """Docstrings and comments of a Python file (string literals in code are data, not references)."""
    source = path.read_text(encoding="utf-8")
    parts = []
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, (ast.Module, ast.ClassDef, ast.FunctionDef, ast.AsyncFunctionDef)) and ast.get_docstring(
            node
        ):
            parts.append(ast.get_docstring(node))
    parts += [
        tok.string for tok in tokenize.generate_tokens(io.StringIO(source).readline) if tok.type == tokenize.COMMENT
    ]
    return "\n".join(parts)


def sources() -> list[tuple[Path, str]]:
    docs = [REPO / "README.md", *sorted((REPO / "docs").glob("*.md"))]
    code = [p for folder in ("warp_quad", "tools", "tests") for p in sorted((REPO / folder).rglob("*.py"))]
    return [(p, p.read_text(encoding="utf-8")) for p in docs] + [(p, python_text(p)) for p in code]


SOURCES = sources()

# ------------------------------------------------------------------------------------------- override examples

CODE_SPAN = re.compile(r"`([A-Za-z_][\w.]*=[^`\s]*)`")
QUOTED = re.compile(r"[\"']([A-Za-z_][\w.]*=[^\"'\s]*)[\"']")
COMMAND_TOKEN = re.compile(r"(?<![\w-])([A-Za-z_][\w.]*=[^\s`'\",)]+)")


def config_key_names() -> set[str]:
    import dataclasses

    from warp_quad.learn.config import LearnerConfig, RunConfig, TrainConfig

    return {f.name for cls in (TrainConfig, RunConfig, LearnerConfig, EnvConfig) for f in dataclasses.fields(cls)}


def override_examples() -> list[tuple[str, str]]:
    """(where, example): code spans and quoted strings with a dotted key, or with a bare key that is a config field
    (the rest are Python keyword arguments), and the key=value words of train command lines."""
    names = config_key_names()
    found = []
    for path, text in SOURCES:
        where = str(path.relative_to(REPO))
        candidates = CODE_SPAN.findall(text) + QUOTED.findall(text)
        for line in text.splitlines():
            if "python -m warp_quad.train" in line:
                candidates += COMMAND_TOKEN.findall(line.split("python -m warp_quad.train", 1)[1])
        for example in candidates:
            key = example.split("=", 1)[0]
            if "." in key or key in names:
                found.append((where, example))
    return sorted(set(found))


def accepted(example: str) -> str | None:
    """None when the train command line or an EnvConfig takes the override, else both errors."""
    errors = []
    try:
        update_from_dict(for_device("cpu"), parse_overrides([example]))
        return None
    except ConfigError as err:
        errors.append(f"as a train override: {err}")
    try:
        apply_overrides(EnvConfig(), [example])
        return None
    except ConfigError as err:
        errors.append(f"as an EnvConfig override: {err}")
    return "; ".join(errors)


EXAMPLES = override_examples()


def test_the_docs_hold_override_examples():
    examples = {e for _, e in EXAMPLES}
    assert {"env.randomization.enabled=false", "learner.gamma=0.98", "sim.dt=0.004"} <= examples


@pytest.mark.parametrize("where, example", EXAMPLES)
def test_override_example_is_accepted(where, example):
    error = accepted(example)
    assert error is None, f"{where}: {example}: {error}"


def test_a_wrong_example_would_be_caught():
    assert "unknown key 'env.randomize'" in accepted("env.randomize=false")
    assert accepted("env.randomization.enabled=false") is None and accepted("sim.decimation=11") is None


# ------------------------------------------------------------------------------------------- file references

PATH = re.compile(
    r"(?<![\w./<>*-])((?:\.\./|/)?[\w.-]+(?:/[\w.-]+)*(?:\.(?:md|py|yaml|yml|xml|sh|toml|txt|png|json|usda)\b|/))"
)
DOC_NAME = re.compile(r"^[A-Z][A-Z0-9_]*\.md$")
MD_LINK = re.compile(r"\]\(([^)\s#]+)")


def reference_problem(path: Path, mention: str) -> str | None:
    """Why `mention` in `path` names no file of this repository (None when it does, or is not a repository path)."""
    if mention.startswith("/"):  # system paths (/tmp, /dev/null) are fine; a workspace path is someone's machine
        return "absolute path outside the repository" if mention.split("/")[1] in ("work", "home", "root") else None
    if mention.startswith("../") or mention.split("/")[0] == "shared":
        return (
            None
            if (path.parent / mention).resolve().is_relative_to(REPO) and (path.parent / mention).exists()
            else "outside the repository"
        )
    head = mention.split("/")[0]
    bare = "/" not in mention.rstrip("/")
    if DOC_NAME.match(mention):
        return None if any((d / mention).exists() for d in (REPO, REPO / "docs", path.parent)) else "no such document"
    if not bare and head in TOP_LEVEL:
        return None if (REPO / mention).exists() else "no such file"
    if not bare and head in SUBPACKAGES and (mention.endswith(".py") or mention.endswith("/")):  # not <run>/eval/x.json
        return None if (PACKAGE / mention).exists() else "no such file in warp_quad/"
    if not bare and DOC_NAME.match(mention.rsplit("/", 1)[1]):  # a document in a folder (not OUT/table1.md, an output)
        return None if (path.parent / mention).exists() else "no such document"
    if bare and mention.endswith(".py"):
        return None if mention in PACKAGE_FILES or (REPO / "tools" / mention).exists() else "no such module file"
    return None  # a run output (config.yaml, metrics.csv, runs/...) or a file a user names


def references() -> list[tuple[str, str]]:
    found = []
    for path, text in SOURCES:
        mentions = set(PATH.findall(text))
        if path.suffix == ".md":
            mentions |= {m for m in MD_LINK.findall(text) if "://" not in m}
        found += [(str(path.relative_to(REPO)), m) for m in mentions]
    return sorted(set(found))


REFERENCES = references()


def test_references_are_found():
    assert ("README.md", "docs/LEARNER.md") in REFERENCES


@pytest.mark.parametrize("where, mention", REFERENCES)
def test_referenced_file_exists(where, mention):
    problem = reference_problem(REPO / where, mention)
    assert problem is None, f"{where} mentions {mention!r}: {problem}"


def test_a_dangling_reference_would_be_caught():
    readme = REPO / "README.md"
    assert reference_problem(readme, "MISSING_NOTES.md") == "no such document"
    assert reference_problem(readme, "../elsewhere/spec/RMP.md") == "outside the repository"
    assert reference_problem(readme, "kernels/segments.py") == "no such file in warp_quad/"
    assert reference_problem(readme, "rmp_reference.py") == "no such module file"
    assert reference_problem(readme, "/work/elsewhere/NOTES.md") == "absolute path outside the repository"
    assert reference_problem(readme, "spec/RMP.md") == "no such document"
    assert reference_problem(readme, "docs/LEARNER.md") is None and reference_problem(readme, "metrics.csv") is None
