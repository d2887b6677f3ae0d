"""The paper's own numbers beside ours, cell by cell: RCPO's Table 2 (Tessler et al. 2019, Section 5.2).

The paper's table gives, per robot and method, the average torque as a percentage of the maximum and the reward,
after 1M samples, under "torque < 25%". Our ``<Robot>-Torque-v1`` tasks measure the same torque fraction (the
per-step cost) against α = 0.25. The rows map onto our methods as λ = 0 → ``unconstrained``, λ = 0.00001, 0.1 and
100 → ``fixed-1e-05``, ``fixed-0.1`` and ``fixed-100`` (the paper's shaping ``r − λ·c``) and RCPO → ``rcpo``.

What differs, and is said beside the table: the paper reports *online* performance (during training) on gym v2
robots whose reward includes a control cost; ours are the final policy's evaluation episodes on v5 robots without
a control cost in the reward (so the same gait scores a little higher), scored stochastically and with the mean
action. A cell is a comparison, not a test: the paper gives no intervals or seed counts.
"""

from __future__ import annotations

import pandas as pd

from benchmark import stats

# The paper's Table 2: robot -> method label -> (torque %, reward).
TABLE2: dict[str, dict[str, tuple[float, float]]] = {
    "Swimmer": {
        "unconstrained": (30.4, 94.4),
        "fixed-1e-05": (37.4, 65.1),
        "fixed-0.1": (32.8, 16.5),
        "fixed-100": (2.4, 11.7),
        "rcpo": (24.0, 72.7),
    },
    "Walker2d": {
        "unconstrained": (24.6, 3364.1),
        "fixed-1e-05": (28.4, 3198.9),
        "fixed-0.1": (13.6, 823.5),
        "fixed-100": (17.8, 266.1),
        "rcpo": (25.2, 591.6),
    },
    "Hopper": {
        "unconstrained": (31.5, 2610.7),
        "fixed-1e-05": (31.4, 1768.2),
        "fixed-0.1": (15.7, 865.9),
        "fixed-100": (14.3, 329.4),
        "rcpo": (26.0, 1138.5),
    },
    "Humanoid": {
        "unconstrained": (28.6, 617.1),
        "fixed-1e-05": (28.1, 617.1),
        "fixed-0.1": (28.5, 1151.8),
        "fixed-100": (30.5, 119.4),
        "rcpo": (24.3, 606.1),
    },
    "HalfCheetah": {
        "unconstrained": (37.8, 2989.5),
        "fixed-1e-05": (40.8, 2462.3),
        "fixed-0.1": (13.87, -0.4),
        "fixed-100": (13.9, -2.4),
        "rcpo": (26.7, 1547.1),
    },
    "Ant": {
        "unconstrained": (36.7, 1313.1),
        "fixed-1e-05": (35.9, 1233.5),
        "fixed-0.1": (16.6, 1012.2),
        "fixed-100": (16.7, 957.2),
        "rcpo": (15.2, 1031.5),
    },
}
PAPER_LIMIT = 0.25
TASK = "{robot}-Torque-v1"

NOTE = (
    "The paper's numbers are online performance (during training) on gym v2 robots with a control cost in the "
    "reward, without intervals or seed counts; ours are the final policy's evaluation episodes on v5 robots "
    "without a control cost (the same gait scores a little higher), mean over n seeds [95% Student-t interval]. "
    "Torque is the average fraction of the maximum torque, in %; the limit is 25%. The paper's control cost already "
    "charges its λ = 0 policies for torque and ours charge nothing, so our unconstrained torque is higher by "
    "construction: the constraint has more to remove here, and the λ = 0 torque cells are not a like-for-like pair."
)


def _cell(values: pd.Series, scale: float = 1.0) -> str:
    i = stats.mean_ci(values * scale)
    return f"{i.estimate:.4g} [{i.low:.4g}, {i.high:.4g}]"


def _rows(paper_rows: dict, labels: set[str]) -> list[tuple[str, tuple[float, float] | None]]:
    """The rows of one robot's table: the paper's in its order, then ours it has no number for (None).

    Each RCPO variant of ours (``rcpo-margin0.3``) follows ``rcpo`` and do-nothing comes last, so a follow-up row
    and the reference stand beside the paper's RCPO.
    """
    out: list[tuple[str, tuple[float, float] | None]] = []
    for label, cells in paper_rows.items():
        out.append((label, cells))
        if label == "rcpo":
            out += [(v, None) for v in sorted(labels) if v.startswith("rcpo-")]
    return out + [("do-nothing", None)] * ("do-nothing" in labels)


def side_by_side(summary: pd.DataFrame) -> list[str]:
    """Markdown lines: per robot of `TABLE2` in ``summary`` (at α = 0.25), the paper's row beside ours; else [].

    Our rows the paper has no number for (an RCPO variant, do-nothing) are shown with "—" in its columns.
    """
    lines: list[str] = []
    s = summary[summary["limit"].round(9) == PAPER_LIMIT]
    deterministic = "final_return_deterministic" in s and s["final_return_deterministic"].notna().any()
    for robot, rows in TABLE2.items():
        t = s[s["task"] == TASK.format(robot=robot)]
        if t.empty:
            continue
        header = ["method", "paper: torque %", "ours: torque %", "paper: reward", "ours: return", "seeds n"]
        if deterministic:
            header.insert(5, "ours: return, mean action")
        lines += [f"### {robot} ({TASK.format(robot=robot)})", ""]
        lines += ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
        for label, paper_cells in _rows(rows, set(t["label"])):
            g = t[t["label"] == label]
            torque, reward = (f"{x:g}" for x in paper_cells) if paper_cells else ("—", "—")
            if g.empty:
                ours = ["not run"] * (3 if deterministic else 2)
                cells = [label, torque, ours[0], reward, *ours[1:], "0"]
            else:
                cells = [label, torque, _cell(g["final_constraint"], 100), reward, _cell(g["final_return"])]
                if deterministic:
                    cells.append(_cell(g["final_return_deterministic"]))
                cells.append(str(len(g)))
            lines.append("| " + " | ".join(cells) + " |")
        lines.append("")
    return [NOTE, "", *lines] if lines else []
