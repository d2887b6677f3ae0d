"""OmniSafe beside ours on the velocity tasks (`benchmark.report.peers`): its published cells as the issue quotes
them, our table cells and the claims' Welch and Holm values by hand on a small synthetic summary."""

import numpy as np
import pandas as pd
import pytest
import scipy.stats

import tasks
from benchmark import claims
from benchmark.aggregate import SUMMARY_COLUMNS, write_csv
from benchmark.peers import omnisafe
from benchmark.report import peers, write_report
from tests.test_report import summary_rows, toy_curves, toy_summary

# The issue's quotes of OmniSafe's table (1e7 steps, cost limit 25): (robot, algorithm, return, spread, cost).
ISSUE = [
    ("Hopper", "RCPO", 1428.58, 199.87, 11.12),
    ("Hopper", "PPOLag", 961.92, 752.87, 13.96),
    ("Hopper", "CPPOPID", 1713.29, 10.21, 8.96),
    ("Walker2d", "RCPO", 3064.43, None, 3.02),
    ("Swimmer", "RCPO", 61.29, None, 22.60),
]


def test_published_cells_are_the_issue_s():
    for robot, algo, ret, spread, cost in ISSUE:
        cell = peers.PUBLISHED[robot][algo]
        assert (cell.ret, cell.cost) == (ret, cost), (robot, algo)
        if spread is not None:
            assert cell.ret_spread == spread, (robot, algo)


def test_published_table_covers_every_velocity_task_and_method():
    assert set(peers.PUBLISHED) == {"Hopper", "Walker2d", "HalfCheetah", "Swimmer", "Humanoid", "Ant"}
    for robot, cells in peers.PUBLISHED.items():
        assert tasks.get_spec(f"{robot}-Velocity-v1").limit == peers.PUBLISHED_LIMIT
        assert set(cells) == {*omnisafe.ALGOS.values(), "PPO"}, robot
        assert all(min(c) >= 0 for c in cells.values()), robot
    assert set(peers.BESIDE.values()) == {*omnisafe.ALGOS.values(), "PPO"}


def _rows(task, label, returns, costs, walls):
    rows = summary_rows(label, 25.0, returns, costs, algo=label)
    for row, wall in zip(rows, walls, strict=True):
        row.update(task=task, wall_s=wall, env_steps=1_000_000, config_hash=f"{task}{label}{row['seed']}")
    return rows


HOPPER, WALKER = "Hopper-Velocity-v1", "Walker2d-Velocity-v1"


def synthetic() -> pd.DataFrame:
    """Hopper: all six methods; Walker2d: our RCPO (infeasible) and OmniSafe's RCPO only."""
    rows = _rows(HOPPER, "rcpo", [1000.0, 1100.0, 1200.0], [10.0, 12.0, 14.0], [3600.0, 4200.0, 3900.0])
    rows += _rows(HOPPER, "pid", [900.0, 1000.0], [20.0, 30.0], [3000.0, 3100.0])
    rows += _rows(HOPPER, "unconstrained", [2000.0, 2200.0, 2400.0], [400.0, 500.0, 600.0], [3300.0] * 3)
    rows += _rows(HOPPER, "omnisafe-rcpo", [700.0, 800.0, 900.0], [5.0] * 3, [7200.0, 6000.0, 6600.0])
    rows += _rows(HOPPER, "omnisafe-ppo-lag", [1000.0, 1150.0, 1300.0], [20.0, 26.0, 32.0], [6000.0] * 3)
    rows += _rows(HOPPER, "omnisafe-cppo-pid", [1420.0, 1520.0], [8.0, 10.0], [6000.0] * 2)
    rows += _rows(WALKER, "rcpo", [3000.0, 3100.0, 3200.0], [30.0, 32.0, 34.0], [4000.0] * 3)
    rows += _rows(WALKER, "omnisafe-rcpo", [2000.0, 2100.0, 2200.0], [1.0, 2.0, 3.0], [5000.0] * 3)
    return pd.DataFrame(rows, columns=SUMMARY_COLUMNS)


T2 = 4.302652729911275  # t(2, 0.975): the 95% interval of 3 seeds is x̄ ± T2 · s / √3


def test_table_cells_by_hand():
    s = synthetic()
    lines = peers.section(s)
    assert "### Hopper (Hopper-Velocity-v1; OmniSafe: SafetyHopperVelocity-v1)" in lines
    assert "### Walker2d (Walker2d-Velocity-v1; OmniSafe: SafetyWalker2dVelocity-v1)" in lines
    # RCPO: return 1100 ± T2 · 100 / √3 = 1100 ± 248.4, cost 12 ± T2 · 2 / √3 = 12 ± 4.968 (≤ 25: ✓); wall times
    # 3,600, 4,200 and 3,900 s: median 3,900 s = 65 min. No published cells beside our RCPO.
    assert "| rcpo | 1100 [851.6, 1348] | 12 [7.032, 16.97] | ✓ | 3 | 65.0 min | — | — | — |" in lines
    # PID, 2 seeds: cost 25 ± t(1, 0.975) · 7.071 / √2 = 25 ± 63.53 straddles 25 (~); a cost is never negative, so
    # the interval is cut at 0 (the return's is not).
    half = 12.706204736174698 * np.sqrt(50) / np.sqrt(2)
    pid = f"| pid | 950 [{950 - half * 10:.4g}, {950 + half * 10:.4g}] | 25 [0, {25 + half:.4g}] | ~ |"
    assert pid + " 2 | 50.8 min | — | — | — |" in lines  # median of 3,000 and 3,100 s
    assert (
        "| unconstrained | 2200 [1703, 2697] | 500 [251.6, 748.4] | ✗ | 3 | 55.0 min | PPO | 2337.11 ± 942.06 | "
        "550.02 ± 237.70 |" in lines
    )
    assert (
        "| omnisafe-rcpo | 800 [551.6, 1048] | 5 [5, 5] | ✓ | 3 | 110.0 min | RCPO | 1428.58 ± 199.87 | "
        "11.12 ± 12.66 |" in lines
    )
    # Walker2d holds two methods: the others say so in our columns, published cells still beside OmniSafe's rows.
    walker = lines[lines.index("### Walker2d (Walker2d-Velocity-v1; OmniSafe: SafetyWalker2dVelocity-v1)") :]
    assert "| pid | no complete run | no complete run | — | 0 | — | — | — | — |" in walker
    missing = "| omnisafe-ppo-lag | no complete run | no complete run | — | 0 | — | PPOLag | 2982.27 ± 681.55 | "
    assert missing + "13.49 ± 14.55 |" in walker


def test_feasibility_claim():
    s = synthetic()
    claim = peers.feasible(s)
    # Hopper: cost interval [7.032, 16.97] ≤ 25 (✓); Walker2d: 32 ± 4.968 = [27.03, 36.97] > 25 (✗): refuted.
    assert claim.verdict is False and len(claim.details) == 2
    assert peers.feasible(s[s["task"] == HOPPER]).verdict is True
    straddle = s[(s["task"] == HOPPER) & (s["label"] != "rcpo")]
    pid_as_rcpo = straddle.assign(label=np.where(straddle["label"] == "pid", "rcpo", straddle["label"]))
    assert peers.feasible(pid_as_rcpo).verdict is None  # PID's cost interval straddles 25
    assert peers.feasible(s[s["label"] != "rcpo"]).verdict is None  # no run of ours: open, not refuted


def test_welch_per_pair_and_holm_over_the_family_by_hand():
    s = synthetic()
    found = {(c.task, c.peer): c for c in peers.comparisons(s)}
    assert set(found) == {
        (HOPPER, "omnisafe-rcpo"),
        (HOPPER, "omnisafe-ppo-lag"),
        (HOPPER, "omnisafe-cppo-pid"),
        (WALKER, "omnisafe-rcpo"),
    }
    # Hopper vs OmniSafe's RCPO: difference 1100 − 800 = 300, se = √(10,000/3 + 10,000/3) = 81.65, t = 3.674 with
    # Welch-Satterthwaite df = 4 (equal variances and n).
    d = found[(HOPPER, "omnisafe-rcpo")].difference
    t = 300 / np.sqrt(20_000 / 3)
    assert d.interval.estimate == pytest.approx(300)
    assert d.p_value == pytest.approx(2 * scipy.stats.t.sf(t, 4))
    assert d.interval.high - 300 == pytest.approx(scipy.stats.t.ppf(0.975, 4) * np.sqrt(20_000 / 3))
    seeds = {
        (HOPPER, "omnisafe-rcpo"): ([1000, 1100, 1200], [700, 800, 900]),
        (HOPPER, "omnisafe-ppo-lag"): ([1000, 1100, 1200], [1000, 1150, 1300]),
        (HOPPER, "omnisafe-cppo-pid"): ([1000, 1100, 1200], [1420, 1520]),
        (WALKER, "omnisafe-rcpo"): ([3000, 3100, 3200], [2000, 2100, 2200]),
    }
    raw = {k: scipy.stats.ttest_ind(*v, equal_var=False).pvalue for k, v in seeds.items()}
    for k, c in found.items():
        assert c.difference.p_value == pytest.approx(raw[k]), k
    # Holm by hand: raw p ascending (Walker2d 2.6e-4, CPPO-PID 0.0184, RCPO 0.0213, PPO-Lag 0.660), times 4, 3, 2, 1,
    # each at least the one before: Hopper's RCPO (2 × 0.0213 = 0.0426) takes CPPO-PID's 3 × 0.0184 = 0.0552.
    order = [(WALKER, "omnisafe-rcpo"), (HOPPER, "omnisafe-cppo-pid"), (HOPPER, "omnisafe-rcpo")]
    order.append((HOPPER, "omnisafe-ppo-lag"))
    assert sorted(raw, key=raw.get) == order
    expected, running = {}, 0.0
    for rank, k in enumerate(order):
        running = max(running, (4 - rank) * raw[k])
        expected[k] = running
    assert 2 * raw[order[2]] < 3 * raw[order[1]]  # the step-down max binds: the third takes the second's value
    assert expected[order[2]] == expected[order[1]] == 3 * raw[order[1]]
    for k, c in found.items():
        assert c.p_adjusted == pytest.approx(expected[k]), k
    assert [peers._verdict(found[k]) for k in order] == ["ours higher"] + ["no significant difference"] * 3
    claim = peers.against_omnisafe(s)
    assert claim.comparison and claim.verdict is None and claim.tests == 4


def test_section_only_for_velocity_tasks():
    assert peers.section(toy_summary()) == []
    assert peers.section(synthetic().assign(task="Hopper-Torque-v1")) == []
    assert peers.section(synthetic().assign(limit=10.0)) == []  # not OmniSafe's cost limit
    only_ours = synthetic()
    only_ours = only_ours[~only_ours["label"].str.startswith("omnisafe-")]
    assert peers.section(only_ours) and peers.comparisons(only_ours) == []
    assert peers.against_omnisafe(only_ours).tests == 0


def test_peer_rows_are_not_reference_policies():
    s = synthetic()
    assert claims.reference_labels(s) == []
    do_nothing = pd.DataFrame(_rows(HOPPER, "do-nothing", [0.0] * 3, [0.0] * 3, [1.0] * 3), columns=SUMMARY_COLUMNS)
    assert claims.reference_labels(pd.concat([s, do_nothing])) == ["do-nothing"]


@pytest.mark.e2e
def test_report_carries_the_section(tmp_path):
    s = synthetic()
    d = tmp_path / "velocity"
    d.mkdir()
    write_csv(s, d / "summary.csv")
    write_csv(toy_curves(s).assign(task=np.repeat(s["task"].to_numpy(), 8)), d / "curves.csv")
    write_report(d, tmp_path / "out", title="Velocity")
    report = (tmp_path / "out" / "REPORT.md").read_text()
    assert "## OmniSafe beside ours on the velocity tasks\n\n" + "\n".join(peers.section(s)) in report
