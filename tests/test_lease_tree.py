"""tools/lease_tree.py: a lease's checkout sends no policies or pictures, and restore gives back the exact index."""

import subprocess

import pytest

EXCLUDE = "/.device/\n"
FILES = {
    "results/gpu_x/table1/walk4_ours_seed0/policy.pt": "actor",
    "results/gpu_x/table1/walk4_ours_seed0/metrics.csv": "samples\n1\n",
    "results/gpu_x/table1/walk2_ours_seed0/learner.pt": "learner",
    "results/campaign/table1/learning.png": "png",
    "docs/images/play_walk4.gif": "gif",
    "warp_quad/__init__.py": "",
}
HIDDEN = {"results/gpu_x/table1/walk4_ours_seed0/policy.pt", "results/campaign/table1/learning.png"}
HIDDEN |= {"docs/images/play_walk4.gif"}


def git(root, *args):
    return subprocess.run(["git", *args], cwd=root, check=True, capture_output=True, text=True).stdout


@pytest.fixture
def checkout(tmp_path):
    git(tmp_path, "init", "-q")
    for path, text in FILES.items():
        (tmp_path / path).parent.mkdir(parents=True, exist_ok=True)
        (tmp_path / path).write_text(text)
    (tmp_path / ".git" / "info").mkdir(exist_ok=True)
    (tmp_path / ".git" / "info" / "exclude").write_text(EXCLUDE)
    git(tmp_path, "add", "-A")
    git(tmp_path, "-c", "user.name=t", "-c", "user.email=t@t", "commit", "-qm", "results")
    return tmp_path


def test_hide_leaves_what_a_lease_reads_and_restore_undoes_it(checkout, load_tool, capsys):
    tool = load_tool("lease_tree")
    assert tool.main(["hide", "--root", str(checkout)]) == 0
    assert set(tool.travelling(checkout)) == set(FILES) - HIDDEN  # learner.pt and metrics travel: resumes read them
    assert all((checkout / path).read_text() == text for path, text in FILES.items())  # nothing left the disk
    assert tool.main(["hide", "--root", str(checkout)]) == 2  # hiding twice would lose the saved state
    assert tool.main(["restore", "--root", str(checkout)]) == 0
    assert set(git(checkout, "ls-files").split()) == set(FILES)
    assert git(checkout, "status", "--porcelain") == ""
    assert (checkout / ".git" / "info" / "exclude").read_text() == EXCLUDE
    assert tool.main(["restore", "--root", str(checkout)]) == 2
    assert "nothing is hidden" in capsys.readouterr().err


def test_restore_repairs_a_commit_made_while_hidden(checkout, load_tool):
    tool = load_tool("lease_tree")
    assert tool.main(["hide", "--root", str(checkout)]) == 0
    git(checkout, "-c", "user.name=t", "-c", "user.email=t@t", "commit", "-qm", "swept the deletions")
    assert tool.main(["restore", "--root", str(checkout)]) == 0
    staged = git(checkout, "diff", "--cached", "--name-status").split("\n")
    assert {line.split("\t")[1] for line in staged if line} == HIDDEN  # their re-addition, staged to commit


def test_hide_refuses_a_staged_change(checkout, load_tool, capsys):
    tool = load_tool("lease_tree")
    (checkout / "warp_quad" / "__init__.py").write_text("x = 1\n")
    git(checkout, "add", "warp_quad/__init__.py")
    assert tool.main(["hide", "--root", str(checkout)]) == 2
    assert "staged changes" in capsys.readouterr().err
    assert set(git(checkout, "ls-files").split()) == set(FILES)


def test_hide_with_nothing_to_hide_changes_nothing(tmp_path, load_tool, capsys):
    tool = load_tool("lease_tree")
    git(tmp_path, "init", "-q")
    (tmp_path / "README.md").write_text("x\n")
    git(tmp_path, "add", "README.md")
    git(tmp_path, "-c", "user.name=t", "-c", "user.email=t@t", "commit", "-qm", "only a readme")
    assert tool.main(["hide", "--root", str(tmp_path)]) == 0
    assert "nothing to hide" in capsys.readouterr().out
    assert tool.main(["restore", "--root", str(tmp_path)]) == 2  # no state was left behind
    assert git(tmp_path, "ls-files").split() == ["README.md"]
