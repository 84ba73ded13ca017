"""The Table 1 numbers the README and docs/RESULTS.md show are the ones the campaign report computed from the
committed data (results/campaign/table1/table1.md, written by `python tools/gpu_queue.py campaign`): a lease that
changes a cell and a doc left behind fail here, not in a reader's hands."""

import re
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parent.parent
CAMPAIGN = REPO / "results" / "campaign" / "table1" / "table1.md"
TASKS = ("walk4", "walk3", "walk2", "walk1")
METHODS = ("ours", "mappo", "ppo")
NUMBER = r"[-+]?\d+(?:\.\d+)?"


def _section(text: str, start: str, end: str) -> str:
    return text[text.index(start) : text.index(end, text.index(start))]


def _rows(table: str) -> list[list[str]]:
    return [
        [cell.strip() for cell in line.strip().strip("|").split("|")]
        for line in table.splitlines()
        if line.startswith("|")
    ]


@pytest.fixture(scope="module")
def campaign() -> dict:
    """{(task, method): (COM x/y/z, success, interval, tracking)} of the randomised table (the learned cells; the
    MPC cells under "mpc", those evaluated), and the comparisons."""
    text = CAMPAIGN.read_text()
    rows = _rows(_section(text, "## Domain randomisation on", "## Ours against"))
    header = rows[0]
    cells = {}
    for row in rows[2:]:
        for method in METHODS:
            cell, tracking = row[header.index(method)], row[header.index(f"{method} tracking")]
            found = re.match(rf"({NUMBER})/({NUMBER})/({NUMBER}), ({NUMBER})% \[({NUMBER}), ({NUMBER})\]", cell)
            assert found, f"{row[0]} / {method}: {cell!r}"
            com, success, interval = found.groups()[:3], found[4], found.groups()[4:6]
            cells[row[0], method] = (com, success, interval, re.match(NUMBER, tracking)[0])
    planner = {}
    for row in rows[2:]:
        cell, tracking = row[header.index("mpc")], row[header.index("mpc tracking")]
        found = re.match(rf"({NUMBER})/({NUMBER})/({NUMBER}), ({NUMBER})% \[({NUMBER}), ({NUMBER})\]", cell)
        if found:
            planner[row[0]] = (found.groups()[:3], found[4], found.groups()[4:6], re.match(NUMBER, tracking)[0])
    against = {}
    for row in _rows(_section(text, "## Ours against", "The paper's success"))[2:]:
        against[row[0], row[1]] = tuple(
            re.match(rf"({NUMBER}) points \[({NUMBER}), ({NUMBER})\]", c).groups() for c in row[3:5]
        )
    return {"cells": cells, "mpc": planner, "against": against}


def test_results_table1_is_the_campaign_report(campaign):
    text = (REPO / "docs" / "RESULTS.md").read_text()
    table = _section(text, "## Table 1 as the committed leases stand", "**Against the paper.**")
    seen, planned = set(), set()
    for row in _rows(table)[2:]:
        found = re.match(r"(walk\d) / (ours|mappo|ppo|mpc)\b", row[0])
        if not found:  # a seed's own row under its pooled cell
            continue
        key = found.groups()
        com = tuple(part.strip() for part in row[1].split("/"))
        success = re.match(rf"\*\*({NUMBER}) %\*\* \[({NUMBER}), ({NUMBER})\]", row[2])
        assert success, f"{key}: {row[2]!r}"
        tracking = re.match(NUMBER, row[3])[0]
        shown = (com, success[1], success.groups()[1:], tracking)
        if key[1] == "mpc":
            assert shown == campaign["mpc"][key[0]], key
            planned.add(key[0])
        else:
            assert shown == campaign["cells"][key], key
            seen.add(key)
    assert seen == set(campaign["cells"])  # every learned cell, once
    assert planned == set(campaign["mpc"])  # and every MPC cell the campaign has


def test_results_comparisons_are_the_campaign_report(campaign):
    text = (REPO / "docs" / "RESULTS.md").read_text()
    table = _section(text, "| task | ours - ppo, success |", "These intervals are")
    for row in _rows(table)[2:]:
        task = row[0]
        shown = [re.match(rf"({NUMBER}) \[({NUMBER}), ({NUMBER})\]", cell).groups() for cell in row[1:4]]
        ppo, mappo = campaign["against"][task, "ppo"], campaign["against"][task, "mappo"]
        assert shown == [ppo[0], mappo[0], mappo[1]], task  # success against ppo, mappo; tracking against mappo


def test_readme_table1_is_the_campaign_report(campaign):
    text = (REPO / "README.md").read_text()
    rows = {row[0]: row for row in _rows(_section(text, "| task | ours | mappo | ppo | mpc |", "\n\n"))[2:]}
    assert set(rows) == set(TASKS)
    for task in TASKS:
        for column, method in enumerate(METHODS, start=1):  # the README's column order
            assert re.match(NUMBER, rows[task][column])[0] == campaign["cells"][task, method][1], (task, method)
        planner = re.match(NUMBER, rows[task][4])  # "not yet (100)" where the campaign has no MPC cell
        assert (planner[0] if planner else None) == campaign["mpc"].get(task, (None, None))[1], (task, "mpc")
