"""warp_quad.utils.provenance: the revision every record names, from git or from $WARP_QUAD_REVISION."""

from warp_quad.utils.provenance import REVISION_VARIABLE, git_commit, git_revision


def test_outside_git_the_revision_is_unknown(tmp_path, monkeypatch):
    monkeypatch.delenv(REVISION_VARIABLE, raising=False)
    assert git_revision(tmp_path) == "unknown"


def test_the_variable_names_the_revision_of_a_copy_without_its_git(tmp_path, monkeypatch):
    monkeypatch.setenv(REVISION_VARIABLE, "2c2bbdc8e0f1-dirty")
    assert git_revision(tmp_path) == "2c2bbdc8e0f1-dirty"
    assert git_revision() == "2c2bbdc8e0f1-dirty"  # it wins over the checkout's own git, which may be stale
    assert git_commit() == {"revision": "2c2bbdc8e0f1", "dirty": True}
    monkeypatch.setenv(REVISION_VARIABLE, "2c2bbdc8e0f1")
    assert git_commit() == {"revision": "2c2bbdc8e0f1", "dirty": False}


def test_an_empty_variable_is_ignored(tmp_path, monkeypatch):
    monkeypatch.setenv(REVISION_VARIABLE, "")
    assert git_revision(tmp_path) == "unknown"
