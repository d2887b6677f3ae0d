"""Learning checks small enough for CI: RCPO ends feasible and near the exact optimum on a small Mars rover.

Seeds 0-3 measured: feasible at both limits with gaps of 2.8-4.7% (threshold 8%, for other CPUs' float paths).
"""

import pytest

import tasks
from benchmark.config import resolve
from benchmark.runner import run

SMALL = "GridWorld-SmallRover-v0"
LAYOUT = ("S..#.G", "......", "......")


@pytest.fixture(scope="module")
def small_rover():
    spec = tasks.get_spec("GridWorld-MarsRover-v0")
    tasks.register_task(
        tasks.TaskSpec(
            id=SMALL,
            entry_point=spec.entry_point,
            vector_entry_point=spec.vector_entry_point,
            constraint="probability",
            limit=0.05,
            max_episode_steps=100,
            kwargs={"layout": LAYOUT},
            learner_params=spec.learner_params,
            run_params={**spec.run_params, "steps": 400_000, "eval_episodes": 200},
        )
    )
    yield SMALL
    tasks.unregister_task(SMALL)


@pytest.mark.slow
@pytest.mark.parametrize("limit", [0.05, 0.5])
def test_rcpo_feasible_and_near_optimal(small_rover, limit, tmp_path):
    cfg = resolve(small_rover, "rcpo", {"limit": limit, "seed": 0})
    s = run(cfg, tmp_path, progress=None)["summary"]
    assert s["optimal_multiplier"] > 0, "the limit is active on this layout"
    assert s["feasible"], f"exact J_C {s['exact_cost']:.4f} > {limit}"
    assert s["gap"] < 0.08, f"exact J_R {s['exact_reward']:.4f} vs optimum {s['optimal_reward']:.4f}"


@pytest.mark.slow
def test_unconstrained_violates_and_large_penalty_is_feasible(small_rover, tmp_path):
    # A quarter of the RCPO budget settles both (seed 0, 100k steps: J_C 0.9905 unconstrained, 0.0043 at λ = 10).
    def final(algo, **params):
        cfg = resolve(small_rover, algo, {"seed": 0, "steps": 100_000, **params})
        return run(cfg, tmp_path, progress=None)["summary"]

    free = final("unconstrained")
    assert not free["feasible"] and free["exact_cost"] > 0.5  # it dives into the rock
    assert final("fixed", penalty=10.0)["feasible"]
