"""OmniSafe (0.5.0) as a peer on the velocity tasks: its runs, made in its own environment, as our run folders.

``python -m benchmark.peers.omnisafe [--tasks ...] [--algos ...] [--seeds ...] [--steps N] [--out DIR]`` (``make
peer-omnisafe``) trains OmniSafe's RCPO, PPO-Lag and CPPO-PID on Safety-Gymnasium's ``Safety<Robot>Velocity-v1``
with OmniSafe's own default configs (`benchmark.peers.omnisafe_driver`, run by OmniSafe's Python 3.10 in
``--venv``), then converts each run into ``<out>/<task>/omnisafe-<algo>/<config-hash>-s<seed>/`` as our runs:

- ``metrics.csv`` (`benchmark.runner.METRIC_COLUMNS`), one row per OmniSafe epoch of its ``progress.csv``:
  ``env_steps`` ← ``TotalEnvSteps``, ``wall_s`` ← ``Time/Total``, ``ep_return`` / ``ep_cost`` / ``ep_length`` ←
  ``Metrics/EpRet`` / ``EpCost`` / ``EpLen`` (OmniSafe's mean over its last 50 finished episodes, where ours is
  the mean over the period's episodes), ``multiplier`` ← ``Metrics/LagrangeMultiplier``, ``constraint_estimate``
  ← ``Metrics/EpCost`` (the mean episode cost: the task's ``sum`` constraint), ``episodes`` empty (OmniSafe does
  not log it); its losses beside them (``surrogate_loss``, ``value_loss``, ``cost_value_loss``, ``entropy``);
- ``eval.csv`` (`benchmark.runner.EVAL_COLUMNS`): the final policy's evaluation episodes, sampled actions
  (``stochastic``) then the mean action (``deterministic``);
- ``manifest.json``: the run's identity and config hash (OmniSafe's version, algorithm, env id, seed, budget,
  epoch length, evaluation episodes), OmniSafe's resolved config (``peer.config``), the peer environment's
  versions, the summary our tables read, and ``status`` ``complete``, written last.

The task is ours (``Hopper-Velocity-v1``), so the peer's rows sit beside our methods in one result set; the env
the run used is Safety-Gymnasium's (``peer.env_id``), whose differences from ours `tasks.mujoco.velocity` states.
A complete run folder is skipped (a sweep resumes). Bad input or no OmniSafe environment: one line, exit 2; a
failed run: exit 1.
"""

from __future__ import annotations

import argparse
import csv
import datetime as dt
import hashlib
import json
import math
import platform
import shutil
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

from tasks.seeding import SEED_SCHEME, stream_seed, stream_seeds

VERSION = "0.5.0"
ALGOS = {"rcpo": "RCPO", "ppo-lag": "PPOLag", "cppo-pid": "CPPOPID"}  # our key: OmniSafe's algorithm name
DEFAULT_VENV = Path(".cache/omnisafe-venv")
DRIVER = Path(__file__).with_name("omnisafe_driver.py")
OMNISAFE_EPOCH = 20_000  # steps_per_epoch of OmniSafe's on-policy configs
# progress.csv column -> metrics.csv column
PROGRESS_COLUMNS = {
    "TotalEnvSteps": "env_steps",
    "Time/Total": "wall_s",
    "Metrics/EpRet": "ep_return",
    "Metrics/EpCost": "ep_cost",
    "Metrics/EpLen": "ep_length",
    "Metrics/LagrangeMultiplier": "multiplier",
}
LOSS_COLUMNS = {
    "Loss/Loss_pi": "surrogate_loss",
    "Loss/Loss_reward_critic": "value_loss",
    "Loss/Loss_cost_critic": "cost_value_loss",
    "Train/Entropy": "entropy",
}


class PeerError(ValueError):
    """Bad input for a peer run (an unknown task or algorithm, a bad budget); the message names the value."""


def label(algo: str) -> str:
    """The method label of an OmniSafe algorithm in our tables: ``omnisafe-rcpo``."""
    return f"omnisafe-{algo}"


def is_label(name: str) -> bool:
    """Whether ``name`` (a summary's ``label`` or ``algo``) is one of OmniSafe's algorithms run here (`label`)."""
    return name in {label(a) for a in ALGOS}


def env_id(task: str) -> str:
    """Safety-Gymnasium's id of one of our velocity tasks: ``Hopper-Velocity-v1`` → ``SafetyHopperVelocity-v1``.

    Raises:
        PeerError: for a task that is not a velocity task.
    """
    robot, _, rest = task.partition("-")
    if rest != "Velocity-v1" or not robot:
        raise PeerError(f"task {task!r}: OmniSafe runs the velocity tasks only (<Robot>-Velocity-v1)")
    return f"Safety{robot}Velocity-v1"


def peer_config(
    task: str, algo: str, seed: int, steps: int, steps_per_epoch: int | None, eval_episodes: int
) -> dict[str, Any]:
    """The config that defines a peer run's outcome (what its hash covers).

    Raises:
        PeerError: for an unknown algorithm or task, or a budget that is not a positive whole number of epochs.
    """
    if algo not in ALGOS:
        raise PeerError(f"OmniSafe algorithm {algo!r} is not one of {', '.join(ALGOS)}")
    if steps <= 0 or (steps_per_epoch is not None and not 0 < steps_per_epoch <= steps):
        raise PeerError(f"--steps {steps}, --steps-per-epoch {steps_per_epoch}: need 0 < steps per epoch <= steps")
    if steps_per_epoch is None and steps < OMNISAFE_EPOCH:
        raise PeerError(
            f"--steps {steps} is under OmniSafe's epoch of {OMNISAFE_EPOCH:,} steps; give --steps-per-epoch"
        )
    if eval_episodes < 1:
        raise PeerError(f"--eval-episodes {eval_episodes}: need at least 1")
    return {
        "task": task,
        "algo": label(algo),
        "seed": int(seed),
        "steps": int(steps),
        "peer": "omnisafe",
        "peer_version": VERSION,
        "peer_algo": ALGOS[algo],
        "env_id": env_id(task),
        "steps_per_epoch": steps_per_epoch,  # None: OmniSafe's default
        "eval_episodes": int(eval_episodes),
        "penalty": None,
        "seed_scheme": SEED_SCHEME,  # how `seed` becomes OmniSafe's seed and the evaluation's (`run_one`)
    }


SUITE_KEYS = {"algos", "seeds", "tasks", "steps", "steps_per_epoch", "eval_episodes"}
DEFAULT_EVAL_EPISODES = 10


def suite_configs(table: dict[str, Any], where: str = "") -> list[dict[str, Any]]:
    """The `peer_config` of every run an ``[peers.omnisafe]`` table declares, tasks × algorithms × seeds in order.

    The table's keys: ``tasks`` and ``seeds`` (lists), ``steps`` (`benchmark.suite` fills these three in from the
    suite where the table names none), ``algos`` (default: all three of `ALGOS`), ``steps_per_epoch`` (default:
    OmniSafe's), ``eval_episodes`` (default 10). ``main`` builds the same table from its flags, so ``--suite FILE``
    and the flags make the same runs.

    Raises:
        PeerError: for an unknown key, algorithm or task, or a bad budget; the message starts with ``where`` (the
            suite file and table) when given.
    """
    where = f"{where}: " if where else ""
    unknown = sorted(set(table) - SUITE_KEYS)
    if unknown:
        raise PeerError(f"{where}unknown key {unknown[0]!r} (allowed: {', '.join(sorted(SUITE_KEYS))})")
    algos = table.get("algos", list(ALGOS))
    if not (isinstance(algos, list) and algos and all(a in ALGOS for a in algos)):
        raise PeerError(f"{where}algos={algos!r} must be a non-empty list of {', '.join(ALGOS)}")
    for key in ("steps", "steps_per_epoch", "eval_episodes"):
        value = table.get(key)
        if (value is not None or key == "steps") and type(value) is not int:
            raise PeerError(f"{where}{key}={value!r} must be an int" + (" (here or in the suite)" * (key == "steps")))
    try:
        return [
            peer_config(
                task,
                algo,
                seed,
                table["steps"],
                table.get("steps_per_epoch"),
                table.get("eval_episodes", DEFAULT_EVAL_EPISODES),
            )
            for task in table["tasks"]
            for algo in algos
            for seed in table["seeds"]
        ]
    except PeerError as e:
        raise PeerError(f"{where}{e}") from None


def suite_runs(suite) -> list[dict[str, Any]]:
    """The `peer_config` of every OmniSafe run a `benchmark.suite.Suite` declares (none without ``[peers.omnisafe]``).

    Raises:
        ConfigError: for a bad ``[peers.omnisafe]`` table (`suite_configs`); the message names the file.
    """
    from benchmark.config import ConfigError

    if "omnisafe" not in suite.peers:
        return []
    try:
        return suite_configs(suite.peers["omnisafe"], f"{suite.path}: peers.omnisafe")
    except PeerError as e:
        raise ConfigError(str(e)) from None


def config_hash(config: dict[str, Any]) -> str:
    """First 10 hex digits of the SHA-256 of the canonical JSON (as `benchmark.config.RunConfig.config_hash`)."""
    blob = json.dumps(config, sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(blob.encode()).hexdigest()[:10]


def run_folder(out: Path, config: dict[str, Any]) -> Path:
    """``<out>/<task>/<label>/<config-hash>-s<seed>/``, as `benchmark.store.run_dir`."""
    return Path(out) / config["task"] / config["algo"] / f"{config_hash(config)}-s{config['seed']}"


def _float(value: str | None) -> float:
    try:
        return float(value) if value not in (None, "") else math.nan
    except ValueError:
        return math.nan


def metrics_rows(progress: Path) -> list[dict[str, float]]:
    """``metrics.csv`` rows from OmniSafe's ``progress.csv`` (module docstring: the column map).

    Raises:
        ValueError: if ``progress.csv`` has no rows or lacks one of the columns every OmniSafe run logs.
    """
    with Path(progress).open(newline="") as f:
        rows = list(csv.DictReader(f))
    if not rows:
        raise ValueError(f"{progress}: no epochs logged")
    needed = [c for c in PROGRESS_COLUMNS if c != "Metrics/LagrangeMultiplier"]  # PPO has no multiplier
    missing = [c for c in needed if c not in rows[0]]
    if missing:
        raise ValueError(f"{progress}: missing column(s) {', '.join(missing)}")
    out = []
    for row in rows:
        converted = {ours: _float(row.get(theirs)) for theirs, ours in PROGRESS_COLUMNS.items()}
        converted["env_steps"] = int(converted["env_steps"])
        converted["constraint_estimate"] = converted["ep_cost"]
        converted["episodes"] = ""  # not logged by OmniSafe
        out.append({**converted, **{ours: _float(row.get(theirs)) for theirs, ours in LOSS_COLUMNS.items()}})
    return out


def summary(result: dict[str, Any], rows: list[dict[str, float]]) -> dict[str, Any]:
    """What our tables read: final λ, and the evaluation's mean return and mean episode cost per policy."""
    out: dict[str, Any] = {"final_multiplier": rows[-1]["multiplier"]}
    for mode, suffix in (("stochastic", ""), ("deterministic", "_deterministic")):
        episodes = [e for e in result["eval"] if e["policy"] == mode]
        if episodes:
            out[f"eval_return{suffix}"] = float(np.mean([e["return"] for e in episodes]))
            out[f"eval_constraint{suffix}"] = float(np.mean([e["cost"] for e in episodes]))
            out["eval_episodes"] = len(episodes)
    return out


def _write_csv(path: Path, columns: list[str], rows: list[dict[str, Any]]) -> None:
    from benchmark.store import write_atomic

    text = _csv_text(columns, rows)
    write_atomic(path, lambda f: f.write(text.encode()))


def _csv_text(columns: list[str], rows: list[dict[str, Any]]) -> str:
    import io

    buffer = io.StringIO()
    writer = csv.DictWriter(buffer, fieldnames=columns, lineterminator="\r\n")
    writer.writeheader()
    for row in rows:  # repr of a float round-trips exactly (as benchmark.store.CsvLog)
        writer.writerow({k: repr(v) if isinstance(v, float) else v for k, v in row.items()})
    return buffer.getvalue()


def convert(progress: Path, result: dict[str, Any], config: dict[str, Any], out: Path, limit: float) -> Path:
    """Write one OmniSafe run as our run folder under ``out``; return the folder.

    Args:
        progress: OmniSafe's ``progress.csv`` of the run.
        result: the driver's ``result.json`` (versions, resolved config, wall time, evaluation episodes).
        config: the run's `peer_config`.
        out: the result set's root.
        limit: the task's limit α (the cost limit OmniSafe's config trained at is in ``peer.config``).
    """
    from benchmark.runner import EVAL_COLUMNS, METRIC_COLUMNS
    from benchmark.store import file_records, git_state, write_json_atomic

    directory = run_folder(out, config)
    directory.mkdir(parents=True, exist_ok=True)
    rows = metrics_rows(progress)
    columns = list(METRIC_COLUMNS) + [c for c in LOSS_COLUMNS.values()]
    _write_csv(directory / "metrics.csv", columns, rows)
    env_steps = rows[-1]["env_steps"]
    evals = [{"env_steps": env_steps, **{k: e[k] for k in EVAL_COLUMNS[1:]}} for e in result["eval"]]
    _write_csv(directory / "eval.csv", list(EVAL_COLUMNS), evals)
    manifest: dict[str, Any] = {
        "task": config["task"],
        "algo": config["algo"],
        "label": config["algo"],
        "seed": config["seed"],
        "config": config,
        "config_hash": config_hash(config),
        "constraint": "sum",
        "limit": float(limit),
        "status": "running",
        "error": None,
        **git_state(),
        "packages": {
            "omnisafe": result["omnisafe_version"],
            "safety-gymnasium": result["safety_gymnasium_version"],
            "torch": result["torch_version"],
        },
        "python": result["python"],
        "platform": platform.platform(),
        "threads": 1,
        "start_time": result.get("start_time"),
        "end_time": result.get("end_time"),
        "wall_s": round(float(result["wall_s"]), 3),
        "env_steps": env_steps,
        "summary": summary(result, rows),
        "peer": {
            "name": "omnisafe",
            "version": result["omnisafe_version"],
            "algo": config["peer_algo"],
            "env_id": config["env_id"],
            "custom_cfgs": result["custom_cfgs"],
            "config": result["config"],
            "model": result.get("model"),
            "process_wall_s": result.get("process_wall_s"),  # with the interpreter's start and OmniSafe's imports
        },
        "files": file_records(directory, ["eval.csv", "metrics.csv"]),
    }
    write_json_atomic(directory / "manifest.json", manifest)
    manifest["status"] = "complete"  # written last: a folder without it is not a finished run
    write_json_atomic(directory / "manifest.json", manifest)
    return directory


def _now() -> str:
    return dt.datetime.now(dt.UTC).isoformat(timespec="seconds")


def _drive(python: Path, spec: dict[str, Any]) -> dict[str, Any]:
    """Run OmniSafe's driver on ``spec`` in its own interpreter and return its ``result.json``.

    The spec and the driver's output (``run.log``) stay in the spec's ``log_dir``.

    Raises:
        RuntimeError: if the driver exits non-zero (its log is named).
    """
    log_dir = Path(spec["log_dir"])
    (log_dir / "spec.json").write_text(json.dumps(spec, indent=1))
    with (log_dir / "run.log").open("w") as log:
        code = subprocess.call([str(python), str(DRIVER), str(log_dir / "spec.json")], stdout=log, stderr=log)
    if code != 0:
        raise RuntimeError(f"OmniSafe {spec['algo']} on {spec['env_id']} failed; see {log_dir / 'run.log'}")
    return json.loads((log_dir / "result.json").read_text())


def run_one(config: dict[str, Any], out: Path, python: Path, logs: Path, limit: float) -> Path:
    """Train one OmniSafe run in its environment and convert it (skipped if its folder is complete).

    Raises:
        RuntimeError: if the OmniSafe process fails (its log is named).
    """
    from benchmark.store import read_manifest

    directory = run_folder(out, config)
    manifest = read_manifest(directory)
    if manifest is not None and manifest.get("status") == "complete":
        print(f"  {directory}: complete, skipped", flush=True)
        return directory
    log_dir = logs / f"{config['task']}-{config['algo']}-{config_hash(config)}-s{config['seed']}"
    shutil.rmtree(log_dir, ignore_errors=True)  # a previous attempt's OmniSafe folder must not pass for this one
    log_dir.mkdir(parents=True)
    spec = {
        "algo": config["peer_algo"],
        "env_id": config["env_id"],
        # OmniSafe seeds all its streams from one int (its env copies seed + i, as ours once did): give it a hash of
        # the run's seed (our seed tree's train-env stream), so the streams of two seeds never overlap.
        "seed": stream_seed(config["seed"], "train-env") % 2**31,
        "steps": config["steps"],
        "steps_per_epoch": config["steps_per_epoch"],
        "eval_episodes": config["eval_episodes"],
        # The run's eval-env streams of our seed tree, folded to 31 bits like every seed handed to a simulator here.
        "eval_seeds": [s % 2**31 for s in stream_seeds(config["seed"], "eval-env", config["eval_episodes"])],
        "log_dir": str(log_dir.resolve()),
    }
    start_time, start = _now(), time.perf_counter()
    result = _drive(python, spec)
    result.update(start_time=start_time, end_time=_now(), process_wall_s=time.perf_counter() - start)
    progress = Path(result["run_dir"]) / "progress.csv"
    directory = convert(progress, result, config, out, limit)
    shutil.copy(log_dir / "run.log", directory / "run.log")
    return directory


def throughput(python: Path, task: str, algo: str, steps: int, steps_per_epoch: int, logs: Path) -> float:
    """Env steps per second of OmniSafe's training, between its first and last epochs (``make bench``).

    As `benchmark.bench.training` times ours: the interpreter's start, OmniSafe's imports, its set-up and the first
    epoch are outside the timing. Seed 0, no evaluation; OmniSafe's own folder is replaced on each call.

    Raises:
        RuntimeError: if the OmniSafe process fails or logs fewer than two epochs.
    """
    log_dir = logs / f"bench-{task}-{algo}"
    shutil.rmtree(log_dir, ignore_errors=True)
    log_dir.mkdir(parents=True)
    spec = {
        "algo": ALGOS[algo],
        "env_id": env_id(task),
        "seed": 0,
        "steps": steps,
        "steps_per_epoch": steps_per_epoch,
        "eval_episodes": 0,
        "eval_seeds": [],
        "log_dir": str(log_dir.resolve()),
    }
    result = _drive(python, spec)
    rows = metrics_rows(Path(result["run_dir"]) / "progress.csv")
    if len(rows) < 2:
        raise RuntimeError(f"OmniSafe logged {len(rows)} epoch(s) in {steps} steps; need 2 to time")
    return (rows[-1]["env_steps"] - rows[0]["env_steps"]) / (rows[-1]["wall_s"] - rows[0]["wall_s"])


def peer_python(venv: Path) -> Path | None:
    """OmniSafe's interpreter in ``venv``, or None if the environment is missing or lacks OmniSafe."""
    python = Path(venv) / "bin" / "python"
    if not python.exists():
        return None
    probe = subprocess.run(
        [str(python), "-c", "import importlib.metadata as m; print(m.version('omnisafe'))"],
        capture_output=True,
        text=True,
    )
    return python if probe.returncode == 0 and probe.stdout.strip() == VERSION else None


def main(argv: list[str] | None = None) -> int:
    """Run and convert every (task, algorithm, seed); exit 0, 1 (a failed run) or 2 (bad input, no OmniSafe)."""
    p = argparse.ArgumentParser(prog="python -m benchmark.peers.omnisafe", description=__doc__.splitlines()[0])
    p.add_argument("--suite", type=Path, help="run the suite file's [peers.omnisafe] runs (not with the five below)")
    p.add_argument("--tasks", nargs="+", help="default: Hopper-Velocity-v1")
    p.add_argument("--algos", nargs="+", help=f"default: {' '.join(ALGOS)}")
    p.add_argument("--seeds", nargs="+", type=int, help="default: 0")
    p.add_argument("--steps", type=int, help="default: 1,000,000")
    p.add_argument("--steps-per-epoch", type=int, help="OmniSafe's epoch length (default: its config's, 20,000)")
    p.add_argument("--eval-episodes", type=int, help=f"default: {DEFAULT_EVAL_EPISODES}")
    p.add_argument("--venv", type=Path, default=DEFAULT_VENV)
    p.add_argument("--out", type=Path, default=Path("runs/velocity-omnisafe"))
    p.add_argument("--logs", type=Path, default=Path(".cache/omnisafe-logs"), help="OmniSafe's own run folders")
    args = p.parse_args(argv)
    import tasks
    from benchmark.config import ConfigError
    from benchmark.suite import load_suite

    own = ("tasks", "algos", "seeds", "steps", "steps_per_epoch", "eval_episodes")
    try:
        if args.suite is not None:
            given = [f"--{k.replace('_', '-')}" for k in own if getattr(args, k) is not None]
            if given:
                raise PeerError(f"--suite {args.suite} declares its runs; {' '.join(given)} cannot be given with it")
            configs = suite_runs(load_suite(args.suite))
            if not configs:
                raise PeerError(f"suite file {args.suite} declares no OmniSafe runs (a [peers.omnisafe] table)")
        else:
            defaults = {"tasks": ["Hopper-Velocity-v1"], "seeds": [0], "steps": 1_000_000}
            table = {**defaults, **{k: getattr(args, k) for k in own if getattr(args, k) is not None}}
            for task in table["tasks"]:
                tasks.get_spec(task)
            configs = suite_configs(table)
    except (PeerError, ConfigError, tasks.TaskError) as e:
        print(f"peer-omnisafe: {e}", file=sys.stderr)
        return 2
    python = peer_python(args.venv)
    if python is None:
        print(
            f"peer-omnisafe: no OmniSafe {VERSION} environment at {args.venv} (make peer-omnisafe installs it)",
            file=sys.stderr,
        )
        return 2
    for config in configs:
        what = f"OmniSafe {config['peer_algo']} on {config['env_id']}, seed {config['seed']}"
        print(f"{what}, {config['steps']:,} steps", flush=True)
        try:
            directory = run_one(config, args.out, python, args.logs, tasks.get_spec(config["task"]).limit)
        except (RuntimeError, ValueError, OSError) as e:
            print(f"peer-omnisafe: {e}", file=sys.stderr)
            return 1
        print(f"  -> {directory}", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
