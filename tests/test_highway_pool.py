"""The v1 highway tasks on EnvPool: exact agreement with highway-env without traffic, frozen config, batching."""

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import tasks
from tasks.highway.bench import FASTER
from tasks.highway.config import COLLISION_CONFIG, FAST_CONFIG
from tasks.highway.envs import CollisionEnv, SpeedEnv
from tasks.highway.pool import COLLISION_POOL_CONFIG, POOL_CONFIG, CollisionPoolVec, SpeedPoolVec, make_pool

envpool = pytest.importorskip("envpool")

POOL_IDS = ["Highway-Collision-v1", "Highway-Speed-v1", "Highway-Speed-v2"]
ACTIONS = (1, 3, 3, 2, 1, 1, 0, 4, 4, 1, 2, 1, 3, 0, 0, 2)  # every meta-action, lane changes both ways
RUNTIME_KEYS = {"num_envs", "batch_size", "num_threads", "max_num_players", "thread_affinity_offset", "base_path"}
RUNTIME_KEYS |= {"seed", "env_seed", "gym_reset_return_info"}


def patch_ego(reference, state) -> None:
    """Put highway-env's ego vehicle in EnvPool's start state (their generators differ; the dynamics must not)."""
    ego, v = reference.highway.vehicle, state.vehicles[0]
    lane = (str(v.lane_from), str(v.lane_to), int(v.lane_index))
    ego.position = np.array([v.x, v.y], dtype=np.float64)
    ego.heading, ego.speed = float(v.heading), float(v.speed)
    ego.lane_index, ego.lane = lane, reference.highway.road.network.get_lane(lane)
    ego.target_lane_index = (str(v.target_lane_from), str(v.target_lane_to), int(v.target_lane_index))
    ego.speed_index, ego.target_speed = int(v.speed_index), float(v.target_speed)


@pytest.mark.parametrize("lane", [0, 1, 2])
@pytest.mark.parametrize(("reference_cls", "pool_cls"), [(CollisionEnv, CollisionPoolVec), (SpeedEnv, SpeedPoolVec)])
def test_no_traffic_rollout_equals_highway_env(reference_cls, pool_cls, lane):
    """EnvPool documents bitwise agreement without traffic: 200 steps from the same start, every step compared."""
    steps = 200
    config = {"vehicles_count": 0, "initial_lane_id": lane, "duration": steps}
    pool = pool_cls(1, [7], steps, config={**config, "max_episode_steps": steps})
    reference = reference_cls(config=config)
    obs = pool.reset()
    reference.reset(seed=0)
    patch_ego(reference, pool.pool.debug_states([0])[0])
    assert np.array_equal(reference.highway.observation_type.observe(), obs[0])
    for t in range(steps):
        action = ACTIONS[t % len(ACTIONS)]
        ref_obs, ref_reward, ref_terminated, ref_truncated, info = reference.step(action)
        _, reward, cost, terminated, truncated, final_obs = pool.step(np.array([action]))
        assert np.array_equal(ref_obs, final_obs[0]), f"observation differs at step {t}"
        assert np.float32(ref_reward) == np.float32(reward[0]), f"reward differs at step {t}"  # EnvPool's dtype
        assert (ref_terminated, ref_truncated) == (bool(terminated[0]), bool(truncated[0]))
        # Costs come from EnvPool's info (crashed; speed as float32): the Speed cost agrees to float32 precision.
        assert cost[0] == pytest.approx(info["cost"], abs=2e-6)
        if ref_terminated or ref_truncated:
            assert t == steps - 1 and ref_truncated, "no traffic: the episode runs to the time limit"


def test_pool_config_is_highway_fast_and_frozen():
    spec = envpool.make_spec("HighwayFast-v0").config._asdict()
    assert set(spec) - RUNTIME_KEYS == set(POOL_CONFIG), "every EnvPool option is frozen in the spec"
    same = {
        "lanes_count": "lanes_count",
        "vehicles_count": "vehicles_count",
        "controlled_vehicles": "controlled_vehicles",
        "duration": "duration",
        "simulation_frequency": "simulation_frequency",
        "policy_frequency": "policy_frequency",
        "ego_spacing": "ego_spacing",
        "vehicles_density": "vehicles_density",
        "right_lane_reward": "right_lane_reward",
        "high_speed_reward": "high_speed_reward",
        "lane_change_reward": "lane_change_reward",
        "normalize_reward": "normalize_reward",
        "offroad_terminal": "offroad_terminal",
        "screen_width": "screen_width",
        "screen_height": "screen_height",
        "scaling": "scaling",
    }
    for pool_key, highway_key in same.items():
        assert POOL_CONFIG[pool_key] == FAST_CONFIG[highway_key], pool_key
    assert [POOL_CONFIG["reward_speed_low"], POOL_CONFIG["reward_speed_high"]] == FAST_CONFIG["reward_speed_range"]
    assert [POOL_CONFIG["centering_position_x"], POOL_CONFIG["centering_position_y"]] == FAST_CONFIG[
        "centering_position"
    ]
    assert POOL_CONFIG["observation_vehicles_count"] == FAST_CONFIG["observation"]["vehicles_count"]
    assert POOL_CONFIG["initial_lane_id"] == -1 and FAST_CONFIG["initial_lane_id"] is None  # a random lane
    assert POOL_CONFIG["collision_reward"] == FAST_CONFIG["collision_reward"]
    assert COLLISION_POOL_CONFIG["collision_reward"] == COLLISION_CONFIG["collision_reward"] == 0
    for task_id in POOL_IDS:
        assert tasks.get_spec(task_id).max_episode_steps == POOL_CONFIG["max_episode_steps"] == 30
    with pytest.raises(ValueError, match="collision_reward is fixed to 0"):
        tasks.make_vec("Highway-Collision-v1", 1, seed=0, config={"collision_reward": -1.0})
    with pytest.raises(ValueError, match="unknown highway-env config key 'lane_count'"):
        tasks.make_vec("Highway-Collision-v1", 1, seed=0, config={"lane_count": 4})


def test_crash_costs_one_ends_the_episode_and_resets_on_the_same_step():
    """Always FASTER crashes; each crash is the step that terminates, and the copy starts afresh right away."""
    pool = tasks.make_vec("Highway-Collision-v1", num_envs=4, seed=0)
    obs = pool.reset()
    crashes = 0
    for _ in range(60):
        obs, reward, cost, terminated, truncated, final_obs = pool.step(np.full(4, FASTER))
        assert np.array_equal(cost == 1.0, terminated), "termination iff crash (offroad_terminal is off)"
        assert (reward >= 0).all(), "collision_reward = 0: no negative reward"
        done = terminated | truncated
        if done.any():
            assert not np.array_equal(obs[done], final_obs[done]), "the copy was reset on the step it ended"
            assert (obs[done][:, 0, 1] != final_obs[done][:, 0, 1]).all()
        crashes += int(terminated.sum())
    assert crashes > 0


def test_copies_are_seeded_one_by_one():
    """Copy i of a pool seeded s runs exactly as a one-copy pool seeded s + i (EnvPool fixes seeds at creation)."""
    actions = np.random.default_rng(0).integers(0, 5, (40, 3))
    big = make_pool(3, [5, 6, 7], POOL_CONFIG)
    small = make_pool(1, [6], POOL_CONFIG)
    a, _ = big.reset()
    b, _ = small.reset()
    assert np.array_equal(a[1], b[0])
    for row in actions:
        a, ra, *_ = big.step(row.astype(np.int32))
        b, rb, *_ = small.step(row[1:2].astype(np.int32))
        assert np.array_equal(a[1], b[0]) and ra[1] == rb[0]


def test_registry_does_not_import_envpool():
    code = "import sys, tasks; assert 'envpool' not in sys.modules; tasks.make('Highway-Speed-v1')"
    subprocess.run([sys.executable, "-c", code], check=True, cwd=Path(__file__).resolve().parent.parent)


def test_scripted_reference_driver_is_a_run_evaluated_like_the_learners(tmp_path):
    """``scripted`` runs a task's reference policy through the same evaluation as a trained one (no training)."""
    from baselines import registry
    from benchmark.config import ConfigError, resolve
    from benchmark.runner import run
    from benchmark.store import read_manifest, run_dir
    from tasks.highway.bench import SLOWER

    known = r"\(known: idle, faster, slower, random, gap\)"
    unknown = rf"policy='reverse' is not a reference policy of Highway-Collision-v1 {known}"
    with pytest.raises(ConfigError, match=unknown):
        resolve("Highway-Collision-v1", "scripted", {"policy": "reverse"})
    with pytest.raises(ConfigError, match="needs a task with reference policies; Hopper-Torque-v1 has none"):
        resolve("Hopper-Torque-v1", "scripted", {"policy": "slower"})
    cfg = resolve("Highway-Collision-v1", "scripted", {"policy": "slower", "eval_episodes": 3, "seed": 7})
    assert cfg.label == "scripted-slower" and cfg.algo_params == {"policy": "slower"}
    other = resolve("Highway-Collision-v1", "scripted", {"policy": "gap", "eval_episodes": 3, "seed": 7})
    assert other.config_hash != cfg.config_hash
    # Nothing is trained, so the learner's settings stay out of the hash.
    with_lr = resolve("Highway-Collision-v1", "scripted", {**cfg.algo_params, "eval_episodes": 3, "seed": 7, "lr": 0.1})
    assert with_lr.config_hash == cfg.config_hash
    run(cfg, tmp_path, progress=None)
    d = run_dir(tmp_path, cfg)
    manifest = read_manifest(d)
    assert manifest["status"] == "complete" and d.parent.name == "scripted-slower"
    evals = (d / "eval.csv").read_text().splitlines()
    assert len(evals) == 1 + 3 and all(line.endswith(",scripted") for line in evals[1:])
    # The policy is applied observation by observation: always SLOWER here.
    policy = registry.algorithm(cfg.algo).untrained_policy(cfg)
    assert (policy.act(np.zeros((4, 5, 5), dtype=np.float32), "scripted") == SLOWER).all()


def test_speed_v2_is_v1_with_the_reward_unnormalised():
    """Same seeds and actions: v2's reward is v1's mapped back from [0, 1] to [−1, 0.5] (highway-env normalises the
    raw reward with lmap over [collision_reward, high_speed + right_lane] = [−1, 0.5]: r_raw = 1.5·r − 1); the
    observations, costs and crashes are v1's."""
    from tasks.highway.pool import SpeedRawPoolVec

    rng = np.random.default_rng(0)
    v1, v2 = SpeedPoolVec(8, range(8), 30), SpeedRawPoolVec(8, range(8), 30)
    v1.reset(), v2.reset()
    crashes = 0
    for _ in range(60):
        action = rng.integers(0, 5, 8)
        obs1, r1, c1, term1, *_ = v1.step(action)
        obs2, r2, c2, term2, *_ = v2.step(action)
        np.testing.assert_array_equal(obs1, obs2)
        np.testing.assert_array_equal(c1, c2)
        np.testing.assert_array_equal(term1, term2)
        np.testing.assert_allclose(r2, 1.5 * r1 - 1.0, atol=1e-6)
        crashes += int(term1.sum())
    assert crashes > 0  # random driving crashes: the −1 of a crash step is compared too
    v1.close(), v2.close()


def test_speed_v2_runs_the_collision_tuned_settings_at_the_reproduction_budget():
    # tasks/hyperparams.toml says v2 changes no DQN or RCPO setting, only the mean constraint's shape; both tasks
    # train for the settling study's budget.
    collision, speed = tasks.get_spec("Highway-Collision-v1"), tasks.get_spec("Highway-Speed-v2")
    assert speed.learner_params == collision.learner_params
    changed = {
        k
        for k in set(speed.run_params) | set(collision.run_params)
        if speed.run_params.get(k) != collision.run_params.get(k)
    }
    assert changed == {"penalty_shape"} and speed.run_params["penalty_shape"] == "centered"
    assert speed.run_params["steps"] == collision.run_params["steps"] == 150_000
