"""RCPO on rsl-rl-lib's PPO (Tessler et al. 2019, Section 5.2: the robotics experiments use PPO).

`baselines.rsl_ppo.RCPOPPO` is a subclass of ``rsl_rl.algorithms.PPO``, selected through the algorithm's
``class_name`` in the runner config (``"baselines.rsl_ppo:RCPOPPO"``); nothing of rsl-rl is copied. It changes
exactly two things:

1. **Stored reward** (`process_env_step`): the rollout storage receives the penalised reward

       r̂_t = r_t − λ · c_t

   so PPO's one critic learns the penalised value (the paper's guiding penalty) and GAE, the clipped surrogate
   and rsl-rl's truncation bootstrap all act on r̂. Other shapes store r_t − κ·(c_t − b)
   (`baselines.multipliers.PenaltyShape`), priced by the tracker; κ and b move only when the tracker closes a
   period, after PPO's update has consumed the rollout, so one rollout is priced with one κ and one b. The reward
   handed back to the runner is left untouched (the subtraction is out of place), so everything logged is the raw
   task reward and the raw cost.
2. **Multiplier** (`update`): once per iteration, after PPO's own update, the run's
   `baselines.constraints.ConstraintTracker` closes the period: Ĵ_C of the rollout (for a ``mean`` constraint the
   average per-step cost of its num_envs × num_steps_per_env steps; for the other kinds the episodes that ended in
   it), one step of the multiplier rule (`RCPOMultiplier`: λ ← clip(λ + η_λ (Ĵ_C − α), 0, λ_max)) and the
   metrics row. The tracker is attached after rsl-rl builds the algorithm (`RCPOPPO.attach`), so rsl-rl's config
   stays plain data.

``fixed`` and ``unconstrained`` are the same class with a frozen multiplier; with λ = 0 it trains bit-identically
to plain rsl-rl PPO (tested).

`baselines.rsl_ppo.RslVecEnv` adapts our batched tasks (`tasks.make_vec`: gymnasium's `SyncVectorEnv` with
same-step autoreset, the final step's cost read from ``final_info``) to rsl-rl's ``VecEnv``: actions clipped to
the action box, ``dones`` = terminated or truncated, ``extras["time_outs"]`` = truncated and not terminated,
``extras["cost"]`` the per-step cost.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import torch

from baselines.atomic import write_atomic
from baselines.constraints import ConstraintTracker
from baselines.learner import MODEL_FILE, Learner, Policy, TrainingRun
from baselines.ppo_config import PPOConfig, scale_actions
from tasks.seeding import SEED_SCHEME, stream_seed


def train_ppo(
    vec,
    tracker: ConstraintTracker,
    cfg: PPOConfig,
    *,
    steps: int,
    seed: int,
    max_episode_length: int,
    seed_scheme: int = SEED_SCHEME,
):
    """Train on a batched task for ``steps`` env steps (whole iterations); return the runner (its ``alg`` inside).

    The network initialisation and the sampled actions draw from the run's ``torch`` stream (`tasks.seeding`).
    """
    from baselines.rsl_ppo import RslVecEnv, make_runner  # rsl-rl (and tensordict) take seconds to import

    torch.manual_seed(stream_seed(seed, "torch", seed_scheme))
    env = RslVecEnv(vec, max_episode_length, action_scaling=cfg.action_scaling)
    iterations = max(1, steps // (cfg.num_envs * cfg.num_steps_per_env))
    runner = make_runner(env, cfg)
    runner.alg.attach(tracker, cfg, iterations)
    runner.learn(num_learning_iterations=iterations, init_at_random_ep_len=False)
    return runner


class PPOPolicy(Policy):
    """The Gaussian policy of rsl-rl's actor: ``stochastic`` samples it, ``deterministic`` is its mean action.

    The stochastic policy is the one trained and constrained; the mean action is evaluated too (robotics papers).
    With ``action_scaling`` the actions are mapped from [−1, 1]^m onto the task's box, as in training.
    """

    modes = ("stochastic", "deterministic")

    def __init__(self, runner, cfg: PPOConfig, box):
        self.runner, self.cfg = runner, cfg
        self.actor = runner.alg.get_policy()
        self.low, self.high = box.low.astype(np.float32), box.high.astype(np.float32)

    def seed(self, seed: int) -> None:
        """Seed torch's global generator: rsl-rl's Gaussian samples from it."""
        torch.manual_seed(seed)

    @torch.no_grad()
    def act(self, obs: np.ndarray, mode: str) -> np.ndarray:
        """Sampled (``stochastic``) or mean (``deterministic``) actions."""
        from tensordict import TensorDict

        batch = TensorDict({"policy": torch.as_tensor(obs, dtype=torch.float32)}, batch_size=[len(obs)])
        actions = self.actor(batch, stochastic_output=mode == "stochastic").numpy()
        return scale_actions(actions, self.low, self.high) if self.cfg.action_scaling else actions

    def save(self, directory: Path) -> None:
        """The actor alone, in rsl-rl's checkpoint layout: no critic, no optimizer state.

        The actor's state dict holds all that acting needs: the MLP, the Gaussian's log σ and the observation
        normaliser's running statistics. ``infos`` is there so that rsl-rl's own
        ``OnPolicyRunner.load(path, load_cfg={"actor": True})`` reads the file too. Written through a file object,
        so the archive inside is named ``archive`` and the bytes do not depend on the temporary file's name.
        """
        state = {"actor_state_dict": self.actor.state_dict(), "infos": None}
        write_atomic(directory / MODEL_FILE, lambda f: torch.save(state, f))


class PPO(Learner):
    """The PPO learner plug-in: rsl-rl-lib's PPO with `RCPOPPO`'s two changes (continuous action boxes)."""

    Config = PPOConfig

    @staticmethod
    def check_spaces(observation_space, action_space) -> str | None:
        """A continuous (Box) action space."""
        from gymnasium import spaces

        return None if isinstance(action_space, spaces.Box) else "needs a continuous (Box) action space"

    def period_env_steps(self) -> int:
        """Env steps per update period."""
        return self.config.num_envs * self.config.num_steps_per_env

    def train(self, run: TrainingRun) -> PPOPolicy:
        """`train_ppo` on the run's env."""
        cfg = self.config
        vec = run.make_env(cfg.num_envs)
        tracker = run.tracker(cfg.num_envs, cfg.gamma)
        runner = train_ppo(
            vec,
            tracker,
            cfg,
            steps=run.steps,
            seed=run.seed,
            max_episode_length=run.max_episode_steps,
            seed_scheme=run.seed_scheme,
        )
        return PPOPolicy(runner, cfg, vec.env.single_action_space)

    def load(self, directory: Path, task: str) -> PPOPolicy:
        """The saved actor (with its observation normaliser), in a one-copy runner of the task.

        Reads the actor-only file `PPOPolicy.save` writes and rsl-rl's full checkpoints (actor, critic, optimizer)
        of earlier runs alike, as plain tensors (``weights_only``: a committed file cannot run code when loaded).
        """
        import tasks
        from baselines.rsl_ppo import RslVecEnv, make_runner

        cfg = dataclasses.replace(self.config, num_envs=1)
        vec = tasks.make_vec(task, 1, seed=0)
        env = RslVecEnv(vec, tasks.get_spec(task).max_episode_steps, action_scaling=cfg.action_scaling)
        runner = make_runner(env, cfg)
        state = torch.load(Path(directory) / MODEL_FILE, weights_only=True, map_location="cpu")
        runner.alg.load(state, load_cfg={"actor": True}, strict=True)
        return PPOPolicy(runner, cfg, vec.env.single_action_space)
