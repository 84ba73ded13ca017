"""Keep what a GPU lease carries small: every device call sends the checkout's tracked files (and the untracked ones
git does not ignore), 64 MiB in all with one wheel folder, and the committed results have outgrown that room. A lease
reads none of the committed policies or pictures (restore needs configs, metrics, evaluations and learner
checkpoints), so for the lease's duration they leave git's index and are ignored; the files stay on disk.

    python tools/lease_tree.py size      what travels now, and what `hide` would leave
    python tools/lease_tree.py hide      untrack the files a lease does not read (before stage.sh)
    python tools/lease_tree.py restore   track them again, exactly as they were (after the lease)

Commit nothing while they are hidden: the commit would delete them. `restore` puts back the index entries of the
commit `hide` saw, so it also repairs a commit made in between (it shows as the files' re-addition, to commit).
"""

from __future__ import annotations

import argparse
import fnmatch
import subprocess
import sys
from pathlib import Path

# what a lease never reads: the exported policies (restore copies evaluations; resumes read learner.pt) and pictures
HIDDEN_PATTERNS = ("results/*/policy.pt", "results/*.png", "results/*.svg", "docs/images/*")
BEGIN, END = "# lease_tree.py hide: begin", "# lease_tree.py hide: end"


def git(*args: str, root: Path, input_text: str | None = None) -> str:
    done = subprocess.run(["git", *args], cwd=root, input=input_text, capture_output=True, text=True)
    if done.returncode != 0:
        raise SystemExit(f"lease_tree.py: git {' '.join(args[:2])} failed: {done.stderr.strip()}")
    return done.stdout


def git_path(root: Path, name: str) -> Path:
    return (root / git("rev-parse", "--git-path", name, root=root).strip()).resolve()  # relative to root


def state_file(root: Path) -> Path:
    return git_path(root, "lease_tree_hidden")


def exclude_file(root: Path) -> Path:
    return git_path(root, "info/exclude")


def travelling(root: Path) -> list[str]:
    """The paths a device call sends: tracked, and untracked but not ignored."""
    out = git("ls-files", "-z", "--cached", "--others", "--exclude-standard", root=root)
    return sorted({p for p in out.split("\0") if p})


def size_of(root: Path, paths: list[str]) -> int:
    return sum((root / p).stat().st_size for p in paths if (root / p).is_file())


def hideable(root: Path) -> list[str]:
    tracked = [p for p in git("ls-files", "-z", root=root).split("\0") if p]
    return [p for p in tracked if any(fnmatch.fnmatch(p, pattern) for pattern in HIDDEN_PATTERNS)]


def size(root: Path) -> int:
    paths, hidden = travelling(root), hideable(root)
    print(f"travels now: {size_of(root, paths) / 1e6:.1f} MB in {len(paths)} files")
    print(f"after hide:  {size_of(root, sorted(set(paths) - set(hidden))) / 1e6:.1f} MB ({len(hidden)} files hidden)")
    return 0


def set_exclude_block(root: Path, lines: list[str]) -> None:
    path = exclude_file(root)
    text = path.read_text() if path.exists() else ""
    if BEGIN in text:
        head, _, rest = text.partition(BEGIN)
        text = head + rest.partition(END)[2].lstrip("\n")
    if lines:
        text = text + ("" if not text or text.endswith("\n") else "\n") + "\n".join([BEGIN, *lines, END]) + "\n"
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(text)


def hide(root: Path) -> int:
    state = state_file(root)
    if state.exists():
        print(f"lease_tree.py: already hidden ({state}); run restore first", file=sys.stderr)
        return 2
    if git("diff", "--cached", "--name-only", root=root).strip():
        print("lease_tree.py: the index has staged changes; commit or unstage them first", file=sys.stderr)
        return 2
    paths = hideable(root)
    if not paths:
        print("nothing to hide")
        return size(root)
    head = git("rev-parse", "HEAD", root=root).strip()
    state.write_text("\n".join([head, *paths]) + "\n")  # first, so that restore can always undo what follows
    git("rm", "-q", "--cached", "--pathspec-from-file=-", "--pathspec-file-nul", root=root, input_text="\0".join(paths))
    set_exclude_block(root, ["/" + p for p in paths])
    print(f"hid {len(paths)} files ({size_of(root, paths) / 1e6:.1f} MB); commit nothing until restore")
    return size(root)


def restore(root: Path) -> int:
    state = state_file(root)
    if not state.exists():
        print("lease_tree.py: nothing is hidden", file=sys.stderr)
        return 2
    head, *paths = state.read_text().split("\n")
    paths = [p for p in paths if p]
    set_exclude_block(root, [])
    if paths:  # the index entries of the commit hide saw; the files on disk were never touched
        listed = "\0".join(paths)
        git("reset", "-q", head, "--pathspec-from-file=-", "--pathspec-file-nul", root=root, input_text=listed)
    state.unlink()
    print(f"restored {len(paths)} files to the index")
    return 0


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("stage", choices=("size", "hide", "restore"))
    parser.add_argument("--root", type=Path, default=None, help="the checkout (default: the current one)")
    args = parser.parse_args(argv)
    root = (args.root or Path.cwd()).resolve()
    root = Path(git("rev-parse", "--show-toplevel", root=root).strip())
    return {"size": size, "hide": hide, "restore": restore}[args.stage](root)


if __name__ == "__main__":
    sys.exit(main())
