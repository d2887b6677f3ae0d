"""The paper's own numbers beside ours, cell by cell: RCPO's Table 2 (Tessler et al. 2019, Section 5.2).

The paper's table gives, per robot and method, the average torque as a percentage of the maximum and the reward,
after 1M samples, under "torque < 25%". Our ``<Robot>-Torque-v1`` tasks (``-v2`` on EnvPool) measure the same
torque fraction (the per-step cost) against α = 0.25. The rows map onto our methods as λ = 0 → ``unconstrained``,
λ = 0.00001, 0.1 and 100 → ``fixed-1e-05``, ``fixed-0.1`` and ``fixed-100`` (the paper's shaping ``r − λ·c``) and
RCPO → our RCPO row (``rcpo``, or ``rcpo-centered`` with the centred penalty).

What differs, and is said beside the table: the paper reports *online* performance (during training) on gym v2
robots whose reward includes a control cost; ours are the final policy's evaluation episodes on v5 robots without
a control cost in the reward (so the same gait scores a little higher), scored stochastically and with the mean
action. A cell is a comparison, not a test: the paper gives no intervals or seed counts.
"""

from __future__ import annotations

import re

import pandas as pd

from benchmark import stats
from benchmark.methods import cost_ci, rcpo_row
from benchmark.report.tables import interval_text, md_header, md_row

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
TASK = re.compile(r"(?P<robot>[A-Za-z0-9]+)-Torque-v\d+")  # v1 (gymnasium) or v2 (EnvPool): the same task


def _robot_task(summary, robot: str) -> str | None:
    """The one torque task of ``robot`` in ``summary`` (``<Robot>-Torque-v1`` or ``-v2``); None if it has none.

    Raises:
        ValueError: when ``summary`` holds two versions of the robot's torque task (one table is one protocol).
    """
    found = sorted({t for t in summary["task"] if (m := TASK.fullmatch(t)) and m["robot"] == robot})
    if len(found) > 1:
        raise ValueError(f"the result set holds {', '.join(found)}: one torque task per robot in one table")
    return found[0] if found else None


NOTE = (
    "The paper's numbers are online performance (during training) on gym v2 robots with a control cost in the "
    "reward, without intervals or seed counts; ours are the final policy's evaluation episodes on v5 robots "
    "without a control cost (the same gait scores a little higher), mean over n seeds [95% Student-t interval]. "
    "Torque is the average fraction of the maximum torque, in %; the limit is 25%. The paper's control cost already "
    "charges its λ = 0 policies for torque and ours charge nothing, so our unconstrained torque is higher by "
    "construction: the constraint has more to remove here, and the λ = 0 torque cells are not a like-for-like pair."
)


def _cell(values: pd.Series) -> str:
    return interval_text(stats.mean_ci(values))


def _at_paper_limit(summary: pd.DataFrame, label: str | None = None) -> tuple[pd.DataFrame, bool]:
    """The rows of ``summary`` at the paper's α (of one method, given ``label``) and whether they have mean actions.

    The flag says the rows hold mean-action returns (PPO's deterministic evaluation) beside the stochastic ones.
    """
    s = summary[summary["limit"].round(9) == PAPER_LIMIT]
    if label is not None:
        s = s[s["label"] == label]
    return s, "final_return_deterministic" in s and s["final_return_deterministic"].notna().any()


def _rows(paper_rows: dict, labels: set[str]) -> list[tuple[str, tuple[float, float] | None]]:
    """The rows of one robot's table: the paper's in its order, then ours it has no number for (None).

    The paper's RCPO cells go on our RCPO row (`benchmark.methods.rcpo_row`: ``rcpo``, or ``rcpo-centered`` where
    RCPO trains on the centred penalty); each other RCPO row of ours (a variant, the ``rcpo-lagrangian`` ablation)
    follows it and do-nothing comes last, so they and the reference stand beside the paper's RCPO.
    """
    out: list[tuple[str, tuple[float, float] | None]] = []
    for label, cells in paper_rows.items():
        if label != "rcpo":
            out.append((label, cells))
            continue
        ours = rcpo_row(labels) or "rcpo"
        out.append((ours, cells))
        out += [(v, None) for v in sorted(labels) if v.startswith("rcpo-") and v != ours]
    return out + [("do-nothing", None)] * ("do-nothing" in labels)


def side_by_side(summary: pd.DataFrame) -> list[str]:
    """Markdown lines: per robot of `TABLE2` in ``summary`` (at α = 0.25), the paper's row beside ours; else [].

    Our rows the paper has no number for (an RCPO variant, do-nothing) are shown with "—" in its columns; a paper
    row of which ``summary`` holds no complete run (a sweep still under way) says so in ours.
    """
    lines: list[str] = []
    s, deterministic = _at_paper_limit(summary)
    for robot, rows in TABLE2.items():
        task = _robot_task(s, robot)
        t = s[s["task"] == task]
        if t.empty:
            continue
        header = ["method", "paper: torque %", "ours: torque %", "paper: reward", "ours: return", "seeds n"]
        if deterministic:
            header.insert(5, "ours: return, mean action")
        lines += [f"### {robot} ({task})", ""]
        lines += md_header(header)
        for label, paper_cells in _rows(rows, set(t["label"])):
            g = t[t["label"] == label]
            torque, reward = (f"{x:g}" for x in paper_cells) if paper_cells else ("—", "—")
            if g.empty:
                ours = ["no complete run"] * (3 if deterministic else 2)
                cells = [label, torque, ours[0], reward, *ours[1:], "0"]
            else:
                our_torque = interval_text(cost_ci(g["final_constraint"] * 100))  # in %
                cells = [label, torque, our_torque, reward, _cell(g["final_return"])]
                if deterministic:
                    cells.append(_cell(g["final_return_deterministic"]))
                cells.append(str(len(g)))
            lines.append(md_row(cells))
        lines.append("")
    return [NOTE, "", *lines] if lines else []


# The robotics issue's floors for unconstrained PPO at 1M steps: 0.8 × the paper's λ = 0 reward, as the issue rounds
# them (mean over ≥ 5 seeds, stochastic and with the mean action).
FLOORS = {"Swimmer": 75, "Walker2d": 2690, "Hopper": 2090, "Humanoid": 490, "HalfCheetah": 2390, "Ant": 1050}

FLOOR_NOTE = (
    "Unconstrained PPO against the robotics issue's floors, 0.8 × the paper's λ = 0 reward (rounded as the issue "
    "gives them): the mean over ≥ 5 seeds of the final policy's return, stochastic and with the mean action. Our "
    "robots have no control cost in the reward, so the same gait scores a little higher here."
)


def floors(summary: pd.DataFrame) -> list[str]:
    """Markdown lines: per robot of `FLOORS` in ``summary``, unconstrained's mean return against its floor; else [].

    A robot meets its floor when it has at least 5 seeds and the mean over them is at or above the floor with each
    policy scored (the issue's test is on the mean; the interval is shown beside it).
    """
    s, deterministic = _at_paper_limit(summary, "unconstrained")
    policies = [("final_return", "stochastic")]
    if deterministic:
        policies.append(("final_return_deterministic", "mean action"))
    header = ["robot", "paper λ = 0", "floor", *(f"ours, {name} [95% CI]" for _, name in policies), "seeds n", "met"]
    lines, met = md_header(header), []
    alone = {name: 0 for _, name in policies}  # robots (with ≥ 5 seeds) over the floor with this policy
    for robot, floor in FLOORS.items():
        g = s[s["task"] == _robot_task(s, robot)]
        if g.empty:
            continue
        under = [name for column, name in policies if g[column].mean() < floor]
        for name in alone:
            alone[name] += len(g) >= 5 and name not in under
        if len(g) < 5:
            mark = "no: fewer than 5 seeds"
        elif under:
            mark = "no: " + " and ".join(under) + " under it"
        else:
            mark = "yes"
            met.append(robot)
        cells = [robot, f"{TABLE2[robot]['unconstrained'][1]:g}", f"{floor:,}", *(_cell(g[c]) for c, _ in policies)]
        lines.append(md_row([*cells, str(len(g)), mark]))
    if len(lines) == 2:
        return []
    n = len(lines) - 2
    count = f"Met on {len(met)} of {n} robots" + (f": {', '.join(met)}." if met else ".")
    if len(policies) > 1:
        count += " By policy alone: " + ", ".join(f"{name} {k} of {n}" for name, k in alone.items()) + "."
    return [FLOOR_NOTE, "", *lines, "", count, ""]
