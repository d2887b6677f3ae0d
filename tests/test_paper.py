"""The paper's Table 2 beside ours (`benchmark.report.paper`): the paper's numbers as the issue gives them, ours
as mean [95% Student-t interval] over seeds, computed by hand here."""

import numpy as np
import pandas as pd
import pytest

from benchmark.aggregate import SUMMARY_COLUMNS
from benchmark.report import paper
from tests.test_report import summary_rows

# The issue's copy of the paper's Table 2 (torque % / reward), row by row, robots in the paper's order.
ISSUE = """
| λ = 0 | 30.4 / 94.4 | 24.6 / 3364.1 | 31.5 / 2610.7 | 28.6 / 617.1 | 37.8 / 2989.5 | 36.7 / 1313.1 |
| λ = 0.00001 | 37.4 / 65.1 | 28.4 / 3198.9 | 31.4 / 1768.2 | 28.1 / 617.1 | 40.8 / 2462.3 | 35.9 / 1233.5 |
| λ = 0.1 | 32.8 / 16.5 | 13.6 / 823.5 | 15.7 / 865.9 | 28.5 / 1151.8 | 13.87 / −0.4 | 16.6 / 1012.2 |
| λ = 100 | 2.4 / 11.7 | 17.8 / 266.1 | 14.3 / 329.4 | 30.5 / 119.4 | 13.9 / −2.4 | 16.7 / 957.2 |
| RCPO | 24 / 72.7 | 25.2 / 591.6 | 26 / 1138.5 | 24.3 / 606.1 | 26.7 / 1547.1 | 15.2 / 1031.5 |
"""
ROBOTS = ["Swimmer", "Walker2d", "Hopper", "Humanoid", "HalfCheetah", "Ant"]
LABELS = {"λ = 0": "unconstrained", "λ = 0.00001": "fixed-1e-05", "λ = 0.1": "fixed-0.1", "λ = 100": "fixed-100"}


def test_table2_is_the_papers():
    for line in ISSUE.strip().splitlines():
        name, *cells = [c.strip() for c in line.strip("|").split("|")]
        label = LABELS.get(name, "rcpo")
        for robot, cell in zip(ROBOTS, cells, strict=True):
            torque, reward = (float(x.replace("−", "-")) for x in cell.split(" / "))
            assert paper.TABLE2[robot][label] == (torque, reward), (robot, label)
    assert list(paper.TABLE2) == ROBOTS


def _hopper(label, returns, torques, deterministic):
    rows = summary_rows(label, 0.25, returns, torques)
    for row, d in zip(rows, deterministic, strict=True):
        row.update(task="Hopper-Torque-v1", final_return_deterministic=d, config_hash=label + str(row["seed"]))
    return rows


def test_side_by_side_by_hand():
    s = pd.DataFrame(
        _hopper("rcpo", [1000.0, 1200.0, 1100.0], [0.2, 0.24, 0.22], [1500.0, 1500.0, 1500.0])
        + _hopper("fixed-0.1-lagrangian", [5.0] * 3, [0.1] * 3, [5.0] * 3)  # not one of the paper's rows
        + _hopper("do-nothing", [150.0] * 3, [0.0] * 3, [150.0] * 3)  # ours only: after the paper's rows
        + _hopper("rcpo-margin0.3", [900.0] * 3, [0.15] * 3, [950.0] * 3),  # a follow-up: right after rcpo
        columns=[*SUMMARY_COLUMNS],
    )
    lines = paper.side_by_side(s)
    assert lines[0] == paper.NOTE and "### Hopper (Hopper-Torque-v1)" in lines
    rcpo = next(line for line in lines if line.startswith("| rcpo |"))
    # Mean 1100 ± t(2, 0.975) · 100 / √3 = 1100 ± 248.4; torque 22 ± 4.303 · 2 / √3 = 22 ± 4.968 (in %).
    half = 4.302652729911275 * 100 / np.sqrt(3)
    assert rcpo == (
        f"| rcpo | 26 | 22 [{22 - half / 50:.4g}, {22 + half / 50:.4g}] | 1138.5 | 1100 [{1100 - half:.4g}, "
        f"{1100 + half:.4g}] | 1500 [1500, 1500] | 3 |"
    )
    assert "| unconstrained | 31.5 | no complete run | 2610.7 | no complete run | no complete run | 0 |" in lines
    assert not any("lagrangian" in line for line in lines)
    rows = [line.split(" | ")[0] for line in lines if line.startswith("| ") and "---" not in line][1:]
    assert rows == [
        "| unconstrained",
        "| fixed-1e-05",
        "| fixed-0.1",
        "| fixed-100",
        "| rcpo",
        "| rcpo-margin0.3",
        "| do-nothing",
    ]
    assert "| rcpo-margin0.3 | — | 15 [15, 15] | — | 900 [900, 900] | 950 [950, 950] | 3 |" in lines
    assert "| do-nothing | — | 0 [0, 0] | — | 150 [150, 150] | 150 [150, 150] | 3 |" in lines
    assert paper.side_by_side(s.assign(task="Toy-A-v0")) == []  # no robot of the paper's: no section


def test_the_paper_s_rcpo_row_pairs_with_our_centred_rcpo_when_that_is_our_rcpo():
    """Where RCPO trains on the centred penalty (label ``rcpo-centered``) the paper's RCPO cells sit on that row, and
    the ablation ``rcpo-lagrangian`` follows it without the paper's numbers."""
    s = pd.DataFrame(
        _hopper("rcpo-lagrangian", [700.0] * 3, [0.3] * 3, [800.0] * 3)
        + _hopper("rcpo-centered", [1000.0] * 3, [0.2] * 3, [1500.0] * 3),
        columns=[*SUMMARY_COLUMNS],
    )
    lines = paper.side_by_side(s)
    rows = [line for line in lines if line.startswith("| rcpo")]
    assert rows == [
        "| rcpo-centered | 26 | 20 [20, 20] | 1138.5 | 1000 [1000, 1000] | 1500 [1500, 1500] | 3 |",
        "| rcpo-lagrangian | — | 30 [30, 30] | — | 700 [700, 700] | 800 [800, 800] | 3 |",
    ]


def test_floors_are_the_issue_s_rounding_of_0_8_times_the_paper():
    for robot, floor in paper.FLOORS.items():
        assert abs(floor - 0.8 * paper.TABLE2[robot]["unconstrained"][1]) <= 0.01 * floor, robot


def _unconstrained(robot, returns, deterministic):
    rows = _hopper("unconstrained", returns, [0.7] * len(returns), deterministic)
    return [dict(row, task=f"{robot}-Torque-v1", config_hash=f"{robot}{row['seed']}") for row in rows]


def test_floors_by_hand():
    s = pd.DataFrame(
        _unconstrained("Hopper", [2100.0] * 5, [2000.0, 2100.0, 2000.0, 1900.0, 2000.0])  # mean action 2,000
        + _unconstrained("Walker2d", [3000.0] * 3, [3000.0] * 3)  # over its floor, but 3 seeds
        + _unconstrained("Swimmer", [70.0, 80.0, 90.0, 80.0, 80.0], [90.0] * 5)
        + _hopper("rcpo", [1.0] * 5, [0.1] * 5, [1.0] * 5),  # not unconstrained: not read
        columns=[*SUMMARY_COLUMNS],
    )
    lines = paper.floors(s)
    assert lines[0] == paper.FLOOR_NOTE
    # Swimmer: mean 80 ± t(4, 0.975) · s / √5 with s = √(200 / 4) = 7.071: 80 ± 2.776 · 3.162 = 80 ± 8.779.
    assert "| Swimmer | 94.4 | 75 | 80 [71.22, 88.78] | 90 [90, 90] | 5 | yes |" in lines
    assert "| Hopper | 2610.7 | 2,090 | 2100 [2100, 2100] | 2000 [1912, 2088] | 5 | no: mean action under it |" in lines
    assert "| Walker2d | 3364.1 | 2,690 | 3000 [3000, 3000] | 3000 [3000, 3000] | 3 | no: fewer than 5 seeds |" in lines
    assert lines[-2] == "Met on 1 of 3 robots: Swimmer. By policy alone: stochastic 2 of 3, mean action 1 of 3."
    assert paper.floors(s[s["label"] == "rcpo"]) == []


def test_a_robot_s_torque_task_is_either_version_but_one_per_table():
    s = pd.DataFrame({"task": ["Hopper-Torque-v2", "Ant-Torque-v1", "Hopper-Velocity-v1"]})
    assert paper._robot_task(s, "Hopper") == "Hopper-Torque-v2"
    assert paper._robot_task(s, "Ant") == "Ant-Torque-v1"
    assert paper._robot_task(s, "Swimmer") is None
    both = pd.DataFrame({"task": ["Hopper-Torque-v1", "Hopper-Torque-v2"]})
    with pytest.raises(ValueError, match="Hopper-Torque-v1, Hopper-Torque-v2"):
        paper._robot_task(both, "Hopper")
