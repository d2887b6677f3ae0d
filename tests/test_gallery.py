"""``rcpo-bench report --gallery`` (`benchmark.report.gallery`): which runs it shows, and the GIF it makes of them."""

import concurrent.futures as cf
import json

import numpy as np
import pandas as pd
import pytest

from benchmark import aggregate
from benchmark.report import gallery, write_report
from benchmark.suite import load_suite
from benchmark.sweep import Progress, run_sweep

TASK = "Highway-Speed-v0"


def _rows(label, returns, constraints, limit=0.1):
    rows = []
    for seed, (r, c) in enumerate(zip(returns, constraints, strict=True)):
        row = {"task": TASK, "label": label, "algo": label.split("-")[0], "limit": limit, "seed": seed}
        row |= {"final_return": r, "final_constraint": c, "feasible": c <= limit, "config_hash": f"{label}{seed}"}
        rows.append(row | {"exact_reward": np.nan, "exact_cost": np.nan, "gap": np.nan})
    return rows


def test_median_seed_and_the_best_feasible_fixed_penalty():
    summary = pd.DataFrame(
        _rows("rcpo", [5.0, 9.0, 7.0], [0.05, 0.06, 0.04])
        + _rows("fixed-1", [8.0, 8.5, 8.2], [0.02, 0.03, 0.02])  # feasible, the higher return of the two
        + _rows("fixed-10", [3.0, 3.1, 2.9], [0.0, 0.0, 0.0])  # feasible
        + _rows("fixed-0.1", [20.0, 21.0, 22.0], [0.5, 0.6, 0.7])  # the best return, infeasible
        + _rows("unconstrained", [30.0, 10.0, 20.0, 40.0], [0.9, 0.9, 0.9, 0.9])
    )
    assert gallery.median_seed(summary, "rcpo") == 2  # returns 5, 9, 7: the median 7 is seed 2's
    assert gallery.median_seed(summary, "unconstrained") == 2  # 10, 20, 30, 40: the lower middle, 20
    (pick,) = gallery.picks(summary)
    assert pick["name"] == TASK
    shown = [(p["role"], p["label"], p["seed"]) for p in pick["panels"]]
    assert shown == [
        ("rcpo", "rcpo", 2),
        ("best feasible fixed penalty", "fixed-1", 2),  # 8.0, 8.5, 8.2: the median 8.2 is seed 2's
        ("unconstrained", "unconstrained", 2),
    ]
    # No feasible fixed penalty: that panel is left out; two limits: one GIF each, named by α.
    two = pd.DataFrame(_rows("rcpo", [1.0], [0.0], 0.1) + _rows("rcpo", [1.0], [0.0], 0.2))
    assert [(p["name"], [x["label"] for x in p["panels"]]) for p in gallery.picks(two)] == [
        (f"{TASK}-alpha0.1", ["rcpo"]),
        (f"{TASK}-alpha0.2", ["rcpo"]),
    ]


@pytest.mark.e2e
def test_gallery_of_a_tiny_sweep_is_one_gif_linked_from_the_report(tmp_path):
    imageio = pytest.importorskip("imageio.v2", reason="the render extra is not installed (uv sync --extra render)")
    suite_file = tmp_path / "suite.toml"
    suite_file.write_text(
        'tasks = ["GridWorld-MarsRover-v0"]\nseeds = [0, 1]\nsteps = 1000\n'
        "[settings]\neval_episodes = 4\nlimit = 0.5\n[algorithms.rcpo]\n[algorithms.unconstrained]\n"
    )
    runs = tmp_path / "runs"
    with cf.ThreadPoolExecutor(1) as executor, open(tmp_path / "progress.txt", "w") as stream:
        run_sweep(load_suite(suite_file), runs, executor, progress=Progress(4, stream=stream))
    summary, _, _ = aggregate.read_results(runs)
    (pick,) = gallery.picks(summary)
    unconstrained = pick["panels"][-1]
    # A chosen run without weights (as in committed folders) is named and skipped; the others are still shown.
    weights = runs / "GridWorld-MarsRover-v0" / "unconstrained" / f"{unconstrained['hash']}-s{unconstrained['seed']}"
    (weights / "model.pt").unlink()
    write_report(runs, tmp_path / "report", frontier_points=0, with_gallery=True)
    index = gallery.section(tmp_path / "report")
    report = (tmp_path / "report" / "REPORT.md").read_text()
    assert "## Gallery" in report and "](gallery/GridWorld-MarsRover-v0.gif)" in report
    assert index[-2].startswith("Not shown (1): GridWorld-MarsRover-v0 unconstrained seed")
    gif = tmp_path / "report" / "gallery" / "GridWorld-MarsRover-v0.gif"
    assert 0 < gif.stat().st_size < 500_000
    frames = imageio.mimread(gif, memtest=False)
    (rcpo,) = json.loads((gif.parent / gallery.INDEX).read_text())["gifs"][0]["panels"]
    length, every = rcpo["length"], rcpo["every"]
    assert rcpo["label"] == "rcpo" and every >= 1
    assert len(frames) == len(range(0, length + 1, every)) + (length % every != 0)
    assert frames[0].shape[1] == gallery.PANEL_WIDTH
    # Rebuilt from its tables without --gallery, the report still links the gallery it has.
    write_report(tmp_path / "report", frontier_points=0)
    assert "](gallery/GridWorld-MarsRover-v0.gif)" in (tmp_path / "report" / "REPORT.md").read_text()


def test_the_stride_bounds_the_longest_evaluation_episode_by_max_frames(tmp_path):
    """Eval episodes of 120 and 1,000 steps: every ceil(1000 / 60) = 17th step, whichever policy had the long one."""
    assert gallery.MAX_FRAMES == 60
    pd.DataFrame({"policy": ["stochastic", "deterministic"], "length": [120, 1000]}).to_csv(tmp_path / "eval.csv")
    assert gallery._stride(tmp_path) == 17
    pd.DataFrame({"policy": ["stochastic"], "length": [45]}).to_csv(tmp_path / "eval.csv")
    assert gallery._stride(tmp_path) == 1
