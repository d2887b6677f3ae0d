"""One run: resolve the config, train, evaluate, and write the run directory (docs/architecture.md).

The run holds its folder's claim (`benchmark.store.claim`) throughout, so no other process executes it at the same
time. The manifest is written with status ``running`` before training and ``complete`` (or ``failed`` with the
error) at the end; every file is written atomically, and ``complete`` is written last, with the size and SHA-256 of
every other file, so a resumed sweep can trust it and tell when a file was lost or changed since.
"""

from __future__ import annotations

import datetime as dt
import sys
import time
import traceback
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import torch

import tasks
from baselines import registry
from baselines.constraints import EpisodeAccumulator, constraint_estimate
from baselines.learner import Policy, TrainingRun
from benchmark import oracle
from benchmark.aggregate import normalised_gap
from benchmark.config import RunConfig
from benchmark.logs import event_files, open_logs
from benchmark.store import (
    CsvLog,
    claim,
    environment_info,
    file_records,
    git_state,
    node_info,
    remove_temporary,
    run_dir,
    run_identity,
    write_atomic,
    write_json_atomic,
)
from tasks.seeding import stream_seed

METRIC_COLUMNS = [
    "env_steps",
    "wall_s",
    "ep_return",
    "ep_cost",
    "ep_length",
    "multiplier",
    "constraint_estimate",
    "episodes",
]
EVAL_COLUMNS = ["env_steps", "episode", "return", "cost", "length", "policy"]
POLICY_FILE = "policy.npy"  # π[s, a] of the final policy of a tabular task
OUTPUT_FILES = ("metrics.csv", "eval.csv", "model.pt", POLICY_FILE)  # what a complete manifest vouches for


class RunFailed(RuntimeError):
    """A run raised; its manifest holds status ``failed`` and the error."""


def _now() -> str:
    return dt.datetime.now(dt.UTC).isoformat(timespec="seconds")


def exact_summary(task: str, limit: float, policy: np.ndarray) -> dict[str, Any]:
    """Exact J_R, J_C of a policy of a tabular task, the optimum, feasibility and the normalised gap.

    The gap is `benchmark.aggregate.normalised_gap`: 0 at the constrained optimum, 1 at the uniform random policy.
    """
    value = oracle.evaluate_policy(oracle.task_model(task), policy)
    ref = oracle.reference(task, float(limit))
    return {
        "exact_reward": value.reward,
        "exact_cost": value.cost,
        "exact_truncation_prob": value.truncation_prob,
        "feasible": bool(value.cost <= limit),
        "gap": normalised_gap(ref["optimal_reward"], value.reward, ref["uniform_reward"]),
        **ref,
    }


def evaluate_episodes(task: str, act: Callable[[np.ndarray], np.ndarray], cfg: RunConfig, gamma: float):
    """Monte-Carlo episodes of a final policy ``act(obs) -> actions``, on the run's ``eval-env`` streams.

    One episode per env copy (``eval_episodes`` copies in one batch): taking the first N episodes to finish from
    fewer copies would over-represent short episodes (here: crashes) and bias both return and constraint.
    """
    n = cfg.eval_episodes
    if n == 0:
        return []
    env = tasks.make_vec(task, n, seed=cfg.seed, purpose="eval-env", scheme=cfg.seed_scheme)
    obs = env.reset()
    totals = EpisodeAccumulator(n, gamma)
    running = np.ones(n, dtype=bool)
    while running.any():
        obs, r, c, terminated, truncated, _ = env.step(act(obs))
        totals.add(r, c, running)
        running &= ~(terminated | truncated)
    ep = totals.pop(np.ones(n, dtype=bool))
    keys = {"return": "return", "cost": "cost", "discounted_cost": "disc_cost"}
    return [{**{k: float(ep[v][i]) for k, v in keys.items()}, "length": int(ep["length"][i])} for i in range(n)]


def write_evaluation(path: Path, cfg: RunConfig, policy: Policy, gamma: float, env_steps: int):
    """Evaluate a final policy in each of its modes and write the episodes to ``path`` (a run's ``eval.csv``).

    The one evaluation of a run, used by the runner after training and by `benchmark.evaluate` on saved weights:
    the policy's sampling stream is seeded once from the run's ``eval-policy`` stream, then each mode plays
    `evaluate_episodes` in the order of ``policy.modes``. Rows are written as they come; on an error the rows
    written so far stay readable in ``path``.

    Returns:
        The episodes of each mode (`evaluate_episodes`), by mode.
    """
    evals = CsvLog(path, list(EVAL_COLUMNS))
    evaluations: dict[str, list[dict[str, Any]]] = {}
    try:
        policy.seed(stream_seed(cfg.seed, "eval-policy", cfg.seed_scheme))
        for name in policy.modes:
            episodes = evaluate_episodes(cfg.task, lambda obs, name=name: policy.act(obs, name), cfg, gamma)
            for i, ep in enumerate(episodes):
                evals.write(
                    {"env_steps": env_steps, "episode": i, **{k: ep[k] for k in EVAL_COLUMNS[2:5]}, "policy": name}
                )
            evaluations[name] = episodes
    finally:
        evals.close()
    return evaluations


def _train(cfg: RunConfig, spec, multiplier, log) -> tuple[Policy, float]:
    """Train with the run's learner plug-in (or build the untrained policy); return it and the learner's γ."""
    learner = registry.make_learner(cfg.learner, cfg.learner_params)
    algorithm = registry.algorithm(cfg.algo)
    if not algorithm.trains:
        return algorithm.untrained_policy(cfg), learner.config.gamma
    run = TrainingRun(
        task=cfg.task,
        steps=cfg.steps,
        seed=cfg.seed,
        constraint=spec.constraint,
        max_episode_steps=spec.max_episode_steps,
        multiplier=multiplier,
        log=log,
        shape=cfg.penalty_rule,
        penalty=algorithm.penalty,
        seed_scheme=cfg.seed_scheme,
    )
    return learner.train(run), learner.config.gamma


def train(cfg: RunConfig, log: Callable[[dict], None] | None = None) -> tuple[Policy, float]:
    """Train the run's policy without writing a run folder (``make bench``); return it and its final λ."""
    multiplier = run_multiplier(cfg)
    policy, _ = _train(cfg, tasks.get_spec(cfg.task), multiplier, log)
    return policy, multiplier.value


def load_trained(directory: Path | str) -> Policy:
    """The final policy saved in a complete run folder (its learner's `load`)."""
    from benchmark.store import read_manifest

    config = read_manifest(Path(directory))["config"]
    return registry.make_learner(config["learner"], config["learner_params"]).load(Path(directory), config["task"])


def run_multiplier(cfg: RunConfig):
    """The multiplier rule of a run (its algorithm plug-in's `multiplier` with the run's settings)."""
    algorithm = registry.algorithm(cfg.algo)
    params = algorithm.Params(**cfg.algo_params) if algorithm.Params is not None else None
    return algorithm.multiplier(cfg, params)


def _progress_printer(total_steps: int, stream) -> Callable[[dict], None]:
    state = {"next": 0.1, "last": time.perf_counter()}

    def show(row: dict) -> None:
        frac = row["env_steps"] / total_steps
        now = time.perf_counter()
        if frac >= state["next"] or now - state["last"] > 30 or frac >= 1.0:
            state["next"] = np.floor(frac * 10 + 1) / 10
            state["last"] = now
            print(
                f"  {100 * frac:5.1f}%  steps {row['env_steps']:>9}  λ {row['multiplier']:8.4f}  "
                f"Ĵ_C {row['constraint_estimate']:7.4f}  return {row['ep_return']:8.4f}  "
                f"{row['wall_s']:6.1f}s",
                file=stream,
                flush=True,
            )

    return show


def run(cfg: RunConfig, out: Path, progress=sys.stderr, logs: tuple[str, ...] = ()) -> dict[str, Any]:
    """Train and evaluate one run holding its folder's claim; write its directory; return the manifest.

    ``logs`` names live log formats written beside ``metrics.csv`` (`benchmark.logs`, checked by
    `benchmark.logs.check_logs`); they do not change the run or its config hash.

    Raises:
        RunHeld: if another process holds the run's claim (it is executing this run now); nothing is written.
        RunFailed: if training or evaluation raised (the manifest then says ``failed`` with the error).
    """
    directory = run_dir(out, cfg)
    with claim(directory):
        return run_claimed(cfg, directory, progress, logs)


def run_claimed(cfg: RunConfig, directory: Path, progress=sys.stderr, logs: tuple[str, ...] = ()) -> dict[str, Any]:
    """`run`, for a caller that holds the claim of the run folder ``directory`` (`benchmark.store.claim`).

    Raises:
        RunFailed: if training or evaluation raised (the manifest then says ``failed`` with the error).
    """
    remove_temporary(directory)  # left by a writer killed mid-file
    for name in (*OUTPUT_FILES, *event_files(directory)):  # a previous attempt's files must not pass for this one's
        (directory / name).unlink(missing_ok=True)
    spec = tasks.get_spec(cfg.task)
    manifest: dict[str, Any] = {
        **run_identity(cfg),
        "constraint": spec.constraint,
        "limit": cfg.limit,
        "status": "running",
        "error": None,
        **git_state(),
        **environment_info(),
        "threads": torch.get_num_threads(),
        "node": node_info(),
        "start_time": _now(),
        "end_time": None,
        "wall_s": None,
        "env_steps": 0,
        "summary": None,
        "logs": list(logs),
    }
    write_json_atomic(directory / "manifest.json", manifest)
    start = time.perf_counter()
    metrics = CsvLog(directory / "metrics.csv", list(METRIC_COLUMNS))
    loggers = []
    try:
        loggers = open_logs(logs, directory)
        multiplier = run_multiplier(cfg)
        show = _progress_printer(cfg.steps, progress) if progress is not None else None
        rows: list[dict] = []

        def log(row: dict) -> None:
            metrics.write(row)
            for logger in loggers:
                logger.write(row)
            rows.append(row)
            if show is not None:
                show(row)

        policy, gamma = _train(cfg, spec, multiplier, log)
        metrics.close()
        for logger in loggers:
            logger.close()
        env_steps = rows[-1]["env_steps"] if rows else 0

        # EVALUATION: Monte-Carlo episodes of the final policy (stochastic, and with the mean action where the
        # learner has one), and its exact value on tabular tasks.
        summary: dict[str, Any] = {"final_multiplier": multiplier.value}
        evaluations = write_evaluation(directory / "eval.csv", cfg, policy, gamma, env_steps)
        for name, episodes in evaluations.items():
            if not episodes:
                continue
            cost, disc, length = ([e[k] for e in episodes] for k in ("cost", "discounted_cost", "length"))
            suffix = "" if name == policy.modes[0] else f"_{name}"
            summary[f"eval_return{suffix}"] = float(np.mean([e["return"] for e in episodes]))
            summary[f"eval_constraint{suffix}"] = constraint_estimate(
                spec.constraint, cost, disc, length, float(np.sum(cost)), int(np.sum(length))
            )
            summary["eval_episodes"] = len(episodes)
        policy.save(directory)
        probabilities = policy.action_probabilities() if tasks.is_tabular(cfg.task) else None
        if probabilities is not None:
            write_atomic(directory / POLICY_FILE, lambda f: np.save(f, probabilities))
            summary.update(exact_summary(cfg.task, cfg.limit, probabilities))
        outputs = sorted([p.name for p in directory.iterdir() if p.name in OUTPUT_FILES] + event_files(directory))
        manifest.update(env_steps=env_steps, summary=summary, files=file_records(directory, outputs))
    except BaseException as e:
        for csv_log in (metrics, *loggers):  # what was logged up to the error stays readable
            csv_log.close()
        manifest.update(
            status="failed",
            error=f"{type(e).__name__}: {e}",
            traceback=traceback.format_exc(),
            end_time=_now(),
            wall_s=round(time.perf_counter() - start, 3),
        )
        write_json_atomic(directory / "manifest.json", manifest)
        if isinstance(e, KeyboardInterrupt):
            raise
        raise RunFailed(f"run {directory} failed: {type(e).__name__}: {e}") from e
    manifest.update(status="complete", end_time=_now(), wall_s=round(time.perf_counter() - start, 3))
    write_json_atomic(directory / "manifest.json", manifest)
    return manifest
