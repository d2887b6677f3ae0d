"""DQN with a penalty multiplier: RCPO on DQN (Tessler et al. 2019, Algorithm 1 with a value-based learner).

The Q-network learns the penalised reward ``r̂ = r − λ·c`` on the fast timescale; λ moves on the slow timescale
from the Monte-Carlo estimate of the original constraint over the episodes finished in each period:

    y       = r − λ·c + γ (1 − terminated) max_a' Q_target(s', a')      (bootstrapped at truncation)
    loss    = E_(s,a,r,c,s')~buffer [ Huber(Q(s, a) − y) ]
    λ       ← clip(λ + η_λ (Ĵ_C − α), 0, λ_max)                         every ``period`` vector steps
    θ_target ← θ                                                       every ``target_update`` gradient steps

The replay buffer keeps the raw reward and the raw cost of each transition, and λ is applied when the target is
computed: a changed λ re-prices the whole buffer at once. (Storing ``r − λ·c`` would leave old transitions priced
at the λ of their time, a mixture of penalties the multiplier never asked for.) Only termination cuts the
bootstrap; a truncated step stores the observation it stopped in and bootstraps from it, since a time limit is not
an outcome of the task. Exploration is ε-greedy with ε decayed linearly; the final policy is greedy in Q.

λ starts moving once ε has decayed to its final value. Before that the behaviour policy is mostly uniform random,
its constraint violation does not depend on λ, and integrating it only winds λ up (measured on the Mars rover: λ
reached its cap of 100 during the decay, and Q learnt to stand still until the time limit).

With ``split_q`` the network has two heads, ``Q_R`` for the reward and ``Q_C`` for the cost, and the penalised
value is their combination at the current λ (the same Bellman target, decomposed):

    a*  = argmax_a' [Q_R,target(s', a') − λ·Q_C,target(s', a')]
    y_R = r + γ (1 − terminated) Q_R,target(s', a*)
    y_C = (c − offset) + γ (1 − terminated) Q_C,target(s', a*)
    loss = Huber(Q_R(s, a) − y_R) + Huber(Q_C(s, a) − y_C),     acting greedily in Q_R − λ·Q_C

``Q_R − λ·Q_C`` then satisfies ``y = r − λ·(c − offset) + γ (1 − terminated) max_a' (Q_R − λ·Q_C)(s', a')``, the
single head's target, so at a fixed λ both learn the same fixed point. What differs is what a change of λ does:
one head has to re-learn its values by regression after every step of λ, two heads are re-priced at once. (On
Highway-Collision a single head did not follow a rising λ: at λ = 22 its greedy policy still crashed in 38.5% of
episodes, unconstrained DQN in 83%, while the same network with λ frozen at 30 crashed in 13.5%; the runs are in
`results/highway-tune/runs`, their numbers in `tasks/hyperparams.toml`.)
The final greedy policy acts at the final λ, saved with the network.

**Whose Ĵ_C moves λ.** By default, the training episodes' (the ε-greedy behaviour policy's). But the policy that is
optimised and scored is the greedy one, and ε-greedy exploration adds violations of its own that no λ removes: on
Highway-Collision (ε = 0.05, 30 decisions per episode) the training crash rate stayed at 0.08-0.16 over 150k steps,
above RCPO's target 0.05, while the greedy policy's was 0.015-0.035 at the end, so λ rose linearly to 21-25 and never
settled (`results/highway-settle`). With ``probe_episodes = n`` each period ends with n greedy episodes on env copies
of their own, and their Ĵ_C, the greedy policy's, is the one the tracker moves λ with (and centres the penalty at).
They are the Monte-Carlo estimate of RCPO's Algorithm 1 for the policy being learnt; their transitions are not
trained on, so the learner's data and schedules are those of the run without a probe.

With a frozen multiplier (``fixed``, ``unconstrained``) this is exactly the same loop.
"""

from __future__ import annotations

import dataclasses
import itertools
from collections.abc import Callable
from pathlib import Path
from typing import Any, ClassVar

import numpy as np
import torch
from torch import nn

from baselines.atomic import write_atomic
from baselines.constraints import ConstraintTracker
from baselines.learner import MODEL_FILE, Learner, Policy, TrainingRun, check_fields
from baselines.multipliers import Multiplier, PenaltyShape, penalised_reward
from tasks.seeding import SEED_SCHEME, stream_seed


@dataclasses.dataclass
class DQNConfig:
    """DQN hyperparameters (defaults: ``tasks/hyperparams.toml``, ``[defaults.dqn]`` and per-task tables).

    Attributes:
        num_envs: parallel envs of the batched task; one vector step collects ``num_envs`` transitions.
        buffer_size: transitions kept in the replay buffer (oldest overwritten first).
        batch_size: transitions per gradient step.
        lr: Adam step size.
        lr_decay: anneal the step size linearly to 0 over the budget (not a Robbins-Monro schedule: the steps have
            a finite sum, and λ's constant step outgrows the shrinking Q step, the reverse of the paper's Assumption
            3). The greedy policy needs Q-values accurate to the per-step reward (0.01 on the Mars rover) while the
            targets carry penalties of λ ≈ 2: a constant step size leaves regression noise that makes the greedy
            policy loop.
        gamma: discount of the Q-targets.
        learning_starts: env steps collected before the first gradient step.
        train_every: vector steps per gradient step.
        target_update: gradient steps between copies of the online network into the target network.
        eps_start, eps_end: ε of the ε-greedy behaviour policy, decayed linearly from start to end ...
        eps_fraction: ... over this fraction of the budget, then kept at ``eps_end``.
        hidden: width of the hidden layers; hidden_layers: their number. With 0 the network is linear, which on
            one-hot observations is a Q-table: no generalisation between states, so the −λ of a rock cannot bleed
            into the values of states far from it (on the Mars rover, a 2×64 MLP at fixed λ = 5 learnt to wander
            until the time limit; exact J_R −2.0).
        max_grad_norm: gradient-norm clip.
        period: vector steps per multiplier update and per metrics row.
        split_q: learn the reward and the cost in two heads, acting on ``Q_R − λ·Q_C`` (module docstring).
        probe_episodes: if > 0, at the end of every period after the ε decay, this many greedy episodes on env
            copies of their own (the run's ``probe-env`` streams) give the Ĵ_C that moves λ, instead of the
            ε-greedy training episodes (module docstring). Their transitions are not trained on; their env steps
            are counted in the metrics column ``probe_env_steps``.
    """

    num_envs: int = 8
    buffer_size: int = 100_000
    batch_size: int = 128
    lr: float = 5e-4
    lr_decay: bool = False
    gamma: float = 0.99
    learning_starts: int = 2_000
    train_every: int = 1
    target_update: int = 250
    eps_start: float = 1.0
    eps_end: float = 0.05
    eps_fraction: float = 0.3
    hidden: int = 64
    hidden_layers: int = 2
    max_grad_norm: float = 10.0
    period: int = 100
    split_q: bool = False
    probe_episodes: int = 0

    # Fields added after runs were committed, at the value that leaves a run as it was: left out of the config hash
    # there (`benchmark.config.RunConfig.semantic`), so those runs keep their hashes.
    HASH_OMITTED_DEFAULTS: ClassVar[dict[str, Any]] = {"probe_episodes": 0}

    def __post_init__(self):
        """Refuse a bad value, naming it (`baselines.learner.check_fields`)."""
        positive = ("num_envs", "buffer_size", "batch_size", "train_every", "target_update", "hidden", "period")
        check_fields(
            self, positive=positive, fractions=("gamma",), probabilities=("eps_start", "eps_end", "eps_fraction")
        )
        if self.probe_episodes < 0:
            raise ValueError(f"probe_episodes={self.probe_episodes} must be >= 0")


class QNetwork(nn.Module):
    """An MLP from an observation to one Q-value per action; integer observations (a ``Discrete`` space) one-hot.

    With ``split=True`` it has a reward head and a cost head (`heads`), and its Q-values are ``Q_R − λ·Q_C`` at the
    λ in its ``penalty`` buffer (saved with the weights).
    """

    def __init__(
        self,
        n_states: int | None,
        obs_shape: tuple[int, ...],
        n_actions: int,
        hidden: int,
        hidden_layers: int,
        split: bool = False,
    ):
        """Create the network for ``n_states`` integer observations, or (``n_states=None``) flattened arrays."""
        super().__init__()
        self.n_states, self.n_actions, self.split = n_states, n_actions, split
        n_in = n_states or int(np.prod(obs_shape))
        sizes = [n_in] + [hidden] * hidden_layers
        body = []
        for a, b in itertools.pairwise(sizes):
            body += [nn.Linear(a, b), nn.ReLU()]
        self.net = nn.Sequential(*body, nn.Linear(sizes[-1], n_actions * (2 if split else 1)))
        if split:
            self.register_buffer("penalty", torch.zeros(()))

    def heads(self, obs: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """``(Q_R, Q_C)``, each ``[batch, actions]``, of a split network."""
        out = self._raw(obs)
        return out[:, : self.n_actions], out[:, self.n_actions :]

    def _raw(self, obs: torch.Tensor) -> torch.Tensor:
        if self.n_states is not None:
            return self.net(nn.functional.one_hot(obs.long(), self.n_states).float())
        return self.net(obs.reshape(len(obs), -1).float())

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        """Q-values ``[batch, actions]`` of a batch of observations (split: ``Q_R − λ·Q_C``)."""
        if self.split:
            q_r, q_c = self.heads(obs)
            return q_r - self.penalty * q_c
        return self._raw(obs)

    @torch.no_grad()
    def action_probabilities(self) -> np.ndarray:
        """``π[s, a]`` of the greedy policy for every state of a tabular task (ties to the lowest action)."""
        q = self(torch.arange(self.n_states))
        return nn.functional.one_hot(q.argmax(-1), q.shape[-1]).double().numpy()


def dqn_targets(
    reward: torch.Tensor,
    cost: torch.Tensor,
    penalty: float,
    next_q_max: torch.Tensor,
    terminated: torch.Tensor,
    gamma: float,
    penalty_offset: float = 0.0,
) -> torch.Tensor:
    """``y = r − λ·(c − offset) + γ (1 − terminated) max_a' Q_target(s', a')``: λ applied to raw reward and cost.

    ``penalty_offset``: see `baselines.multipliers.penalised_reward` (0: the paper's ``r − λ·c``).
    """
    penalised = penalised_reward(reward, cost, penalty, penalty_offset)
    return penalised + gamma * (1.0 - terminated.float()) * next_q_max


def split_targets(
    reward: torch.Tensor,
    cost: torch.Tensor,
    penalty: float,
    next_q_r: torch.Tensor,
    next_q_c: torch.Tensor,
    terminated: torch.Tensor,
    gamma: float,
    penalty_offset: float = 0.0,
) -> tuple[torch.Tensor, torch.Tensor]:
    """``(y_R, y_C)`` of the split heads: both bootstrapped at ``a* = argmax_a' Q_R − λ·Q_C`` (module docstring).

    ``next_q_r``, ``next_q_c``: the target network's heads at s', ``[batch, actions]``.
    """
    best = (next_q_r - penalty * next_q_c).argmax(-1, keepdim=True)
    alive = gamma * (1.0 - terminated.float())
    y_r = reward + alive * next_q_r.gather(1, best).squeeze(1)
    y_c = (cost - penalty_offset) + alive * next_q_c.gather(1, best).squeeze(1)
    return y_r, y_c


class ReplayBuffer:
    """A ring buffer of ``(s, a, r, c, s', terminated)`` with the raw reward and raw cost."""

    def __init__(self, capacity: int, obs_shape: tuple[int, ...], obs_dtype, rng: np.random.Generator):
        """Allocate ``capacity`` transitions; ``rng`` draws the mini-batches."""
        self.capacity, self.size, self.pos, self.rng = capacity, 0, 0, rng
        self.obs = np.zeros((capacity, *obs_shape), dtype=obs_dtype)
        self.next_obs = np.zeros((capacity, *obs_shape), dtype=obs_dtype)
        self.action = np.zeros(capacity, dtype=np.int64)
        self.reward = np.zeros(capacity, dtype=np.float32)
        self.cost = np.zeros(capacity, dtype=np.float32)
        self.terminated = np.zeros(capacity, dtype=bool)

    def add(self, obs, action, reward, cost, next_obs, terminated) -> None:
        """Append a batch of transitions (one per env)."""
        idx = (self.pos + np.arange(len(action))) % self.capacity
        self.obs[idx], self.action[idx], self.reward[idx], self.cost[idx] = obs, action, reward, cost
        self.next_obs[idx], self.terminated[idx] = next_obs, terminated
        self.pos = int((self.pos + len(action)) % self.capacity)
        self.size = min(self.size + len(action), self.capacity)

    def sample(self, batch_size: int) -> dict[str, torch.Tensor]:
        """A uniform mini-batch as tensors."""
        idx = self.rng.integers(0, self.size, batch_size)
        names = ("obs", "action", "reward", "cost", "next_obs", "terminated")
        return {k: torch.from_numpy(getattr(self, k)[idx]) for k in names}


def train_dqn(
    env,
    multiplier: Multiplier,
    cfg: DQNConfig,
    *,
    steps: int,
    seed: int,
    constraint: str,
    log: Callable[[dict], None],
    shape: PenaltyShape | None = None,
    seed_scheme: int = SEED_SCHEME,
    make_probe_env: Callable[[int], Any] | None = None,
) -> QNetwork:
    """Train on a batched task (`tasks.make_vec`) with discrete actions for ``steps`` env steps; return Q.

    ``make_probe_env(n)`` builds the batched env of the greedy probe (``n`` copies on the run's ``probe-env``
    streams); it is needed when ``cfg.probe_episodes > 0``.

    ``shape`` is the penalty's shape (`baselines.multipliers.PenaltyShape`; default: the paper's ``r − λ·c``). The
    buffer holds raw rewards and costs, so every target is priced with the tracker's current coefficient and offset.
    The network initialisation draws from the run's ``torch`` stream, exploration and replay sampling from its
    ``learner`` stream (`tasks.seeding`, ``seed`` the run's seed).

    ``log`` receives one dict per period with the metrics columns of docs/architecture.md (raw reward and raw cost)
    and the mean TD loss, Q-value and ε of the period.
    """
    torch.manual_seed(stream_seed(seed, "torch", seed_scheme))
    rng = np.random.default_rng(stream_seed(seed, "learner", seed_scheme))
    n_envs = cfg.num_envs
    if env.n_actions is None:
        raise ValueError("the dqn learner needs a discrete action space")
    n_actions = env.n_actions
    obs = env.reset()
    obs_shape = tuple(np.shape(obs)[1:])
    q = QNetwork(env.n_states, obs_shape, n_actions, cfg.hidden, cfg.hidden_layers, cfg.split_q)
    target = QNetwork(env.n_states, obs_shape, n_actions, cfg.hidden, cfg.hidden_layers, cfg.split_q)
    target.load_state_dict(q.state_dict())
    # One multi-tensor kernel per step instead of a loop over the layers: the same numbers (tests/test_dqn.py),
    # fewer Python calls in the one-gradient-step-per-env-step loop that dominates a run's time.
    optimizer = torch.optim.Adam(q.parameters(), lr=cfg.lr, foreach=True)
    buffer = ReplayBuffer(cfg.buffer_size, obs_shape, np.int64 if env.n_states else np.float32, rng)
    n_vector_steps = max(1, steps // n_envs)
    decay_steps = max(1, int(cfg.eps_fraction * n_vector_steps))

    track = ConstraintTracker(constraint, multiplier, n_envs, cfg.gamma, log, shape, ("td_loss", "q_mean"))
    probe_env = make_probe_env(cfg.probe_episodes) if cfg.probe_episodes else None
    probe_steps = 0
    gradient_steps = 0
    if cfg.split_q:  # the heads are combined at the current λ (acting); it changes only at the end of a period
        q.penalty.fill_(track.coefficient)

    for step in range(1, n_vector_steps + 1):
        # ACT: ε-greedy on the online network.
        epsilon = cfg.eps_start + (cfg.eps_end - cfg.eps_start) * min(1.0, (step - 1) / decay_steps)
        with torch.no_grad():
            actions = q(torch.as_tensor(obs)).argmax(-1).numpy()
        explore = rng.random(n_envs) < epsilon
        actions = np.where(explore, rng.integers(0, n_actions, n_envs), actions)
        next_obs, reward, cost, terminated, truncated, final_obs = env.step(actions)
        done = terminated | truncated
        track.step(reward, cost, done, f"env step {step * n_envs}")

        # STORE the raw reward and cost; where an episode ended, s' is the observation it ended in.
        stored_next = np.array(next_obs, copy=True)
        if done.any():
            stored_next[done] = np.asarray(final_obs)[done]
        buffer.add(obs, actions, reward, cost, stored_next, terminated)
        obs = next_obs

        # Q UPDATE (fast timescale) on targets priced with the current λ.
        if step * n_envs >= cfg.learning_starts and step % cfg.train_every == 0:
            if cfg.lr_decay:
                optimizer.param_groups[0]["lr"] = cfg.lr * (1.0 - (step - 1) / n_vector_steps)
            batch = buffer.sample(cfg.batch_size)
            taken = batch["action"][:, None]
            if cfg.split_q:
                with torch.no_grad():
                    y_r, y_c = split_targets(
                        batch["reward"],
                        batch["cost"],
                        track.coefficient,
                        *target.heads(batch["next_obs"]),
                        batch["terminated"],
                        cfg.gamma,
                        track.offset,
                    )
                q_r, q_c = (h.gather(1, taken).squeeze(1) for h in q.heads(batch["obs"]))
                loss = nn.functional.smooth_l1_loss(q_r, y_r) + nn.functional.smooth_l1_loss(q_c, y_c)
                q_taken = q_r - track.coefficient * q_c
            else:
                with torch.no_grad():
                    next_q_max = target(batch["next_obs"]).max(-1).values
                y = dqn_targets(
                    batch["reward"],
                    batch["cost"],
                    track.coefficient,
                    next_q_max,
                    batch["terminated"],
                    cfg.gamma,
                    track.offset,
                )
                q_taken = q(batch["obs"]).gather(1, taken).squeeze(1)
                loss = nn.functional.smooth_l1_loss(q_taken, y)
            track.check_loss(loss.item(), f"env step {step * n_envs}")
            optimizer.zero_grad()
            loss.backward()
            nn.utils.clip_grad_norm_(q.parameters(), cfg.max_grad_norm)
            optimizer.step()
            gradient_steps += 1
            if gradient_steps % cfg.target_update == 0:
                target.load_state_dict(q.state_dict())
            track.record(td_loss=loss.item(), q_mean=q_taken.mean().item())

        # MULTIPLIER UPDATE (slow timescale) from the period's Ĵ_C; λ waits for the ε decay (module docstring).
        if step % cfg.period == 0 or step == n_vector_steps:
            warmed_up = step > decay_steps
            probe, probe_columns = None, {}
            if probe_env is not None:
                if warmed_up:
                    probe = greedy_episodes(probe_env, q, cfg.gamma)
                    probe_steps += int(probe["steps"])
                probe_columns = {
                    "probe_return": float(np.mean(probe["return"])) if probe else float("nan"),
                    "probe_env_steps": probe_steps,
                }
            track.end_period(step * n_envs, warmed_up=warmed_up, probe=probe, epsilon=epsilon, **probe_columns)
            if cfg.split_q:
                q.penalty.fill_(track.coefficient)
    if probe_env is not None and hasattr(probe_env, "close"):
        probe_env.close()
    return q


def greedy_episodes(env, q: QNetwork, gamma: float) -> dict[str, Any]:
    """One greedy episode on every copy of the batched ``env`` (each copy's first episode from a fresh reset).

    Returns per-episode arrays ``return``, ``cost``, ``disc_cost`` (Σ_t γ^t c_t) and ``length``, and ``steps``, the
    env steps taken (copies that finish early keep stepping until the last one finishes; those steps are counted,
    their episodes are not).
    """
    obs = env.reset()
    n = len(obs)
    ret, cost, disc, length = (np.zeros(n) for _ in range(4))
    running = np.ones(n, dtype=bool)
    discount = np.ones(n)
    steps = 0
    while running.any():
        with torch.no_grad():
            actions = q(torch.as_tensor(obs)).argmax(-1).numpy()
        obs, reward, c, terminated, truncated, _ = env.step(actions)
        steps += n
        ret += np.where(running, reward, 0.0)
        cost += np.where(running, c, 0.0)
        disc += np.where(running, discount * c, 0.0)
        length += running
        discount *= gamma
        running &= ~(terminated | truncated)
    return {"return": ret, "cost": cost, "disc_cost": disc, "length": length, "steps": steps}


class GreedyPolicy(Policy):
    """The greedy policy argmax_a Q(s, a) of a trained `QNetwork` (mode ``greedy``)."""

    modes = ("greedy",)

    def __init__(self, q: QNetwork):
        self.q = q

    @torch.no_grad()
    def act(self, obs: np.ndarray, mode: str) -> np.ndarray:
        """The greedy actions."""
        return self.q(torch.as_tensor(obs)).argmax(-1).numpy()

    def save(self, directory: Path) -> None:
        """The Q-network's state dict."""
        write_atomic(directory / MODEL_FILE, lambda f: torch.save(self.q.state_dict(), f))

    def action_probabilities(self) -> np.ndarray | None:
        """π[s, a] of the greedy policy on a tabular task, else None."""
        return self.q.action_probabilities() if self.q.n_states is not None else None


class DQN(Learner):
    """The DQN learner plug-in (discrete actions; Discrete or Box observations)."""

    Config = DQNConfig

    @staticmethod
    def check_spaces(observation_space, action_space) -> str | None:
        """Discrete actions; a Discrete (one-hot) or Box observation."""
        from gymnasium import spaces

        if isinstance(action_space, spaces.Discrete) and isinstance(observation_space, spaces.Discrete | spaces.Box):
            return None
        return "needs discrete actions and a Discrete or Box observation"

    def period_env_steps(self) -> int:
        """Env steps per update period."""
        return self.config.num_envs * self.config.period

    def train(self, run: TrainingRun) -> GreedyPolicy:
        """`train_dqn` on the run's env."""

        def make_probe_env(n: int):
            return run.make_env(n, purpose="probe-env")

        env = run.make_env(self.config.num_envs)
        q = train_dqn(env, run.multiplier, self.config, **run.loop_args(), make_probe_env=make_probe_env)
        return GreedyPolicy(q)

    def load(self, directory: Path, task: str) -> GreedyPolicy:
        """The saved Q-network."""
        from gymnasium import spaces

        from tasks.registry import observation_action_spaces

        obs, act = observation_action_spaces(task)
        n_states = int(obs.n) if isinstance(obs, spaces.Discrete) else None
        shape = () if n_states else tuple(obs.shape)
        q = QNetwork(n_states, shape, int(act.n), self.config.hidden, self.config.hidden_layers, self.config.split_q)
        q.load_state_dict(torch.load(Path(directory) / MODEL_FILE, weights_only=True))
        return GreedyPolicy(q)
