"""RCPO on DQN: targets by hand (termination vs truncation), λ applied at target time, raw transitions stored."""

import gymnasium
import numpy as np
import pytest
import torch
from gymnasium import spaces

from baselines import dqn
from baselines.dqn import DQNConfig, ReplayBuffer, dqn_targets, train_dqn
from baselines.multipliers import FixedMultiplier, RCPOMultiplier
from tasks.vector import GymVecAdapter


class Counter(gymnasium.Env):
    """Observation = [steps taken]; reward 1 per step; cost = the action (0 or 1); ends at ``end_at``.

    ``terminal=True`` ends by termination, else the time limit (``max_episode_steps = end_at``) truncates.
    """

    def __init__(self, end_at: int, terminal: bool):
        self.end_at, self.terminal = end_at, terminal
        self.observation_space = spaces.Box(0.0, 100.0, (1,), np.float32)
        self.action_space = spaces.Discrete(2)

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.t = 0
        return np.array([0.0], dtype=np.float32), {}

    def step(self, action):
        self.t += 1
        terminated = self.terminal and self.t == self.end_at
        return np.array([float(self.t)], dtype=np.float32), 1.0, terminated, False, {"cost": float(action)}


def counter_vec():
    """Copy 0 terminates after 3 steps, copy 1 is truncated after 5."""

    def terminal():
        return gymnasium.wrappers.TimeLimit(Counter(3, True), max_episode_steps=1000)

    def truncated():
        return gymnasium.wrappers.TimeLimit(Counter(5, False), max_episode_steps=5)

    return GymVecAdapter([terminal, truncated], seeds=[0, 1])


def test_targets_by_hand_terminal_vs_truncated():
    # y = r − λ·c + γ (1 − terminated) max Q'. With λ = 2, γ = 0.9:
    #   terminated: 1 − 2·1 + 0 = −1;  truncated (not terminated): 0.5 − 0 + 0.9·4 = 4.1;  running: 0 − 2·0.5 + 0.9·1
    y = dqn_targets(
        reward=torch.tensor([1.0, 0.5, 0.0]),
        cost=torch.tensor([1.0, 0.0, 0.5]),
        penalty=2.0,
        next_q_max=torch.tensor([3.0, 4.0, 1.0]),
        terminated=torch.tensor([True, False, False]),
        gamma=0.9,
    )
    torch.testing.assert_close(y, torch.tensor([-1.0, 4.1, -0.1]))


def test_a_changed_multiplier_reprices_the_whole_buffer():
    buffer = ReplayBuffer(8, (1,), np.float32, np.random.default_rng(0))
    buffer.add(
        np.zeros((4, 1)),
        np.array([0, 1, 0, 1]),
        np.ones(4),
        np.array([0.0, 1.0, 0.5, 2.0]),
        np.ones((4, 1)),
        np.array([False, False, True, False]),
    )
    batch = buffer.sample(16)
    next_q = torch.full((16,), 3.0)
    before = dqn_targets(batch["reward"], batch["cost"], 0.5, next_q, batch["terminated"], 0.99)
    after = dqn_targets(batch["reward"], batch["cost"], 1.5, next_q, batch["terminated"], 0.99)
    # The stored transitions are raw, so raising λ by 1 lowers every target by exactly its cost.
    torch.testing.assert_close(before - after, batch["cost"])
    assert set(batch["reward"].tolist()) == {1.0}


def test_training_stores_raw_transitions_and_the_final_observation(monkeypatch):
    added = []

    class Recording(ReplayBuffer):
        def add(self, obs, action, reward, cost, next_obs, terminated):
            added.append((obs.copy(), action.copy(), reward.copy(), cost.copy(), next_obs.copy(), terminated.copy()))
            super().add(obs, action, reward, cost, next_obs, terminated)

    monkeypatch.setattr(dqn, "ReplayBuffer", Recording)
    cfg = DQNConfig(num_envs=2, learning_starts=4, batch_size=4, period=5, eps_start=1.0, eps_end=1.0)
    rows = []
    train_dqn(counter_vec(), FixedMultiplier(7.0), cfg, steps=20, seed=0, constraint="sum", log=rows.append)
    obs, action, reward, cost, next_obs, terminated = (np.stack(x) for x in zip(*added, strict=True))
    np.testing.assert_array_equal(reward, 1.0)  # raw reward: no −λ·c stored
    np.testing.assert_array_equal(cost, action)  # raw cost
    # Copy 0 terminates on its 3rd step: s' = [3] (not the reset observation [0]) and terminated = True.
    assert next_obs[2, 0, 0] == 3.0 and terminated[2, 0] and obs[3, 0, 0] == 0.0
    # Copy 1 is truncated on its 5th step: s' = [5] is stored for the bootstrap, terminated = False.
    assert next_obs[4, 1, 0] == 5.0 and not terminated[4, 1] and obs[5, 1, 0] == 0.0
    assert not terminated[:, 1].any()
    assert [r["env_steps"] for r in rows] == [10, 20] and all(r["multiplier"] == 7.0 for r in rows)


def test_multiplier_waits_for_the_end_of_exploration():
    # ε stays 1 (eps_end = 1), so actions, and with them costs, stay random after the decay period on every stream.
    cfg = DQNConfig(num_envs=2, learning_starts=4, batch_size=4, period=2, eps_fraction=0.5, eps_end=1.0)
    multiplier = RCPOMultiplier(limit=0.0, learning_rate=1.0)
    rows = []
    train_dqn(counter_vec(), multiplier, cfg, steps=40, seed=0, constraint="sum", log=rows.append)
    lam = [r["multiplier"] for r in rows]
    # 20 vector steps, ε decays over the first 10: λ is frozen at 0 until then, and rises after (cost > α = 0).
    assert all(v == 0.0 for v in lam[:5]) and lam[-1] > 0


def test_the_multi_tensor_adam_trains_to_the_same_network_as_the_per_layer_one(monkeypatch):
    """The learner's Adam runs with ``foreach=True`` for speed: it must give the per-layer loop's numbers bit for bit,
    or committed runs made before the change would no longer be what the code makes."""
    cfg = DQNConfig(num_envs=2, learning_starts=4, batch_size=8, period=5, hidden=16, split_q=True)

    def trained(foreach):
        adam = torch.optim.Adam
        monkeypatch.setattr(torch.optim, "Adam", lambda params, **kw: adam(params, **{**kw, "foreach": foreach}))
        rows = []
        q = train_dqn(
            counter_vec(),
            RCPOMultiplier(limit=0.5, learning_rate=0.1),
            cfg,
            steps=200,
            seed=3,
            constraint="sum",
            log=rows.append,
        )
        monkeypatch.setattr(torch.optim, "Adam", adam)
        return q.state_dict(), [{k: v for k, v in r.items() if k != "wall_s"} for r in rows]

    (fast, fast_rows), (loop, loop_rows) = trained(True), trained(False)
    assert fast_rows == loop_rows and fast_rows[-1]["td_loss"] > 0
    assert all(torch.equal(fast[k], loop[k]) for k in loop)


@pytest.mark.slow
def test_dqn_learns_the_unconstrained_optimum_of_the_mars_rover(tmp_path):
    from benchmark.config import resolve
    from benchmark.runner import run

    settings = {"learner": "dqn", "steps": 60_000, "eval_episodes": 20}
    manifest = run(resolve("GridWorld-MarsRover-v0", "unconstrained", settings), tmp_path, progress=None)
    s = manifest["summary"]
    # Unconstrained, the fastest end is the nearest rock (J_R* = −0.0532, J_C = 1): greedy Q must find it.
    assert s["exact_reward"] == pytest.approx(s["unconstrained_reward"], abs=0.005) and s["exact_cost"] > 0.99
    policy = np.load(next(tmp_path.rglob("policy.npy")))
    assert set(np.unique(policy)) == {0.0, 1.0} and (policy.sum(axis=1) == 1).all()  # greedy: one-hot rows


def test_dqn_space_checks():
    from benchmark.config import ConfigError, resolve

    with pytest.raises(ConfigError, match="learner 'dqn' needs discrete actions"):
        resolve("Hopper-Torque-v0", "rcpo", {"learner": "dqn"})
    with pytest.raises(ConfigError, match=r"eps_end=1\.5 must be in \[0, 1\]"):
        resolve("GridWorld-MarsRover-v0", "rcpo", {"learner": "dqn", "eps_end": 1.5})
    with pytest.raises(ConfigError, match="target_update=0 must be > 0"):
        resolve("GridWorld-MarsRover-v0", "rcpo", {"learner": "dqn", "target_update": 0})


@pytest.mark.e2e
@pytest.mark.parametrize("task_id", ["Highway-Collision-v0", "Highway-Speed-v0"])
def test_short_dqn_run_on_highway(task_id, tmp_path):
    import pandas as pd

    from benchmark.config import resolve
    from benchmark.runner import run

    # highway-env simulates about 12 policy steps a second here: 200 steps are 4 periods of 50, TD steps from 50 on.
    cfg = resolve(task_id, "rcpo", {"steps": 200, "period": 50, "learning_starts": 50, "eval_episodes": 2})
    manifest = run(cfg, tmp_path, progress=None)
    assert manifest["status"] == "complete" and manifest["env_steps"] == 200
    metrics = pd.read_csv(next(tmp_path.rglob("metrics.csv")))
    assert len(metrics) == 4 and metrics["td_loss"].iloc[1:].notna().all()
    evals = pd.read_csv(next(tmp_path.rglob("eval.csv")))
    assert list(evals["policy"]) == ["greedy", "greedy"] and evals["cost"].ge(0).all()


def test_split_targets_by_hand():
    # λ = 2, γ = 0.9, offset 0.25. s' heads: Q_R = [3, 5], Q_C = [0, 2] → Q_R − λ·Q_C = [3, 1]: a* = 0 (not the
    # reward head's argmax). Running: y_R = 1 + 0.9·3 = 3.7, y_C = (0.5 − 0.25) + 0.9·0 = 0.25. Terminated: y_R = 1,
    # y_C = 0.25.
    y_r, y_c = dqn.split_targets(
        reward=torch.tensor([1.0, 1.0]),
        cost=torch.tensor([0.5, 0.5]),
        penalty=2.0,
        next_q_r=torch.tensor([[3.0, 5.0], [3.0, 5.0]]),
        next_q_c=torch.tensor([[0.0, 2.0], [0.0, 2.0]]),
        terminated=torch.tensor([False, True]),
        gamma=0.9,
        penalty_offset=0.25,
    )
    torch.testing.assert_close(y_r, torch.tensor([3.7, 1.0]))
    torch.testing.assert_close(y_c, torch.tensor([0.25, 0.25]))


def test_split_heads_combine_to_the_single_heads_target():
    # y_R − λ·y_C must equal r − λ·(c − offset) + γ (1 − terminated) max_a' (Q_R − λ·Q_C)(s', a') for any heads.
    gen = torch.Generator().manual_seed(0)
    q_r, q_c = torch.randn(64, 5, generator=gen), torch.rand(64, 5, generator=gen)
    reward, cost = torch.randn(64, generator=gen), torch.rand(64, generator=gen)
    terminated = torch.rand(64, generator=gen) < 0.3
    y_r, y_c = dqn.split_targets(reward, cost, 3.0, q_r, q_c, terminated, 0.95, 0.1)
    single = dqn_targets(reward, cost, 3.0, (q_r - 3.0 * q_c).max(-1).values, terminated, 0.95, 0.1)
    torch.testing.assert_close(y_r - 3.0 * y_c, single)


def test_a_split_network_acts_and_is_saved_at_its_penalty(tmp_path):
    q = dqn.QNetwork(None, (3,), 4, hidden=8, hidden_layers=1, split=True)
    q.penalty.fill_(2.5)
    obs = torch.randn(6, 3)
    q_r, q_c = q.heads(obs)
    torch.testing.assert_close(q(obs), q_r - 2.5 * q_c)
    dqn.GreedyPolicy(q).save(tmp_path)
    loaded = dqn.QNetwork(None, (3,), 4, hidden=8, hidden_layers=1, split=True)
    loaded.load_state_dict(torch.load(tmp_path / "model.pt", weights_only=True))
    assert loaded.penalty.item() == 2.5
    torch.testing.assert_close(loaded(obs), q(obs))


@pytest.mark.e2e
def test_a_split_q_run_acts_at_its_final_multiplier(tmp_path):
    import pandas as pd

    from benchmark.config import resolve
    from benchmark.runner import load_trained, run

    settings = {"steps": 600, "period": 100, "learning_starts": 100, "eval_episodes": 2, "split_q": True}
    cfg = resolve("Highway-Collision-v1", "rcpo", {**settings, "multiplier_lr": 1.0})
    assert run(cfg, tmp_path, progress=None)["status"] == "complete"
    final = pd.read_csv(next(tmp_path.rglob("metrics.csv")))["multiplier"].iloc[-1]
    policy = load_trained(next(tmp_path.rglob("manifest.json")).parent)
    assert final > 0 and policy.q.penalty.item() == pytest.approx(final)


class _Constant(torch.nn.Module):
    """A stand-in Q-network whose greedy action is always ``action``."""

    def __init__(self, action: int):
        super().__init__()
        self.action = action

    def forward(self, obs):
        q = torch.zeros(len(obs), 2)
        q[:, self.action] = 1.0
        return q


def test_greedy_episodes_by_hand():
    # Greedy action 1 costs 1 per step. Copy 0 terminates after 3 steps, copy 1 is truncated after 5; copy 0 keeps
    # stepping (into its next episode) until copy 1 ends: 5 vector steps of 2 copies, copy 0's extra steps ignored.
    out = dqn.greedy_episodes(counter_vec(), _Constant(1), gamma=0.5)
    assert list(out["length"]) == [3, 5] and list(out["return"]) == [3.0, 5.0] and list(out["cost"]) == [3.0, 5.0]
    assert out["disc_cost"] == pytest.approx([1 + 0.5 + 0.25, 1 + 0.5 + 0.25 + 0.125 + 0.0625])
    assert out["steps"] == 10


class _Steady(gymnasium.Env):
    """Reward 2 and cost 0.3 on every step, whatever the action; truncated after 4 steps."""

    observation_space = spaces.Box(0.0, 100.0, (1,), np.float32)
    action_space = spaces.Discrete(2)

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        return np.array([0.0], dtype=np.float32), {}

    def step(self, action):
        return np.array([1.0], dtype=np.float32), 2.0, False, False, {"cost": 0.3}


def test_the_probe_moves_the_multiplier_with_the_greedy_policy_s_constraint():
    # Training on the counter (cost = the action, ε = 1: random), probing on _Steady (cost 0.3 per step): once ε's
    # decay is over, Ĵ_C is the probe's 0.3 exactly and λ rises by η (0.3 − α) = 1 × 0.2 per period; before it, λ
    # waits and the probe does not run. The behaviour's own estimate, a multiple of 1/4, is never 0.3.
    cfg = DQNConfig(num_envs=2, learning_starts=4, batch_size=4, period=2, eps_fraction=0.5, eps_end=1.0)
    cfg.probe_episodes = 2
    rows, built = [], []

    def make_probe_env(n):
        built.append(n)
        steady = lambda: gymnasium.wrappers.TimeLimit(_Steady(), max_episode_steps=4)  # noqa: E731
        return GymVecAdapter([steady] * n, seeds=list(range(n)))

    multiplier = RCPOMultiplier(limit=0.1, learning_rate=1.0)
    train_dqn(
        counter_vec(),
        multiplier,
        cfg,
        steps=40,
        seed=0,
        constraint="mean",
        log=rows.append,
        make_probe_env=make_probe_env,
    )
    assert built == [2]
    cold = [r for r in rows if r["env_steps"] <= 20]  # ε decays over the first 10 vector steps (20 env steps)
    warm = [r for r in rows if r["env_steps"] > 20]
    assert cold and warm
    assert all(np.isnan(r["probe_return"]) and r["probe_env_steps"] == 0 and r["multiplier"] == 0 for r in cold)
    assert [r["constraint_estimate"] for r in warm] == pytest.approx([0.3] * len(warm))
    assert [r["multiplier"] for r in warm] == pytest.approx([0.2 * (i + 1) for i in range(len(warm))])
    assert all(r["probe_return"] == 8.0 for r in warm)
    assert [r["probe_env_steps"] for r in warm] == [8 * (i + 1) for i in range(len(warm))]


def test_the_probe_is_off_by_default_and_out_of_the_hash_then():
    from benchmark.config import resolve

    off = resolve("GridWorld-MarsRover-v0", "rcpo", {"learner": "dqn"})
    assert "probe_episodes" not in off.semantic()["learner_params"]
    on = resolve("GridWorld-MarsRover-v0", "rcpo", {"learner": "dqn", "probe_episodes": 20})
    assert on.semantic()["learner_params"]["probe_episodes"] == 20 and on.config_hash != off.config_hash
    with pytest.raises(Exception, match="probe_episodes=-1 must be >= 0"):
        resolve("GridWorld-MarsRover-v0", "rcpo", {"learner": "dqn", "probe_episodes": -1})
