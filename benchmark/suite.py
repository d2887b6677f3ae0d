"""Suite files: a reproduction as data (TOML), expanded into validated run configs before anything runs.

A suite names tasks, algorithms with their sweep values, seeds, a budget and shared settings::

    name = "gridworld-smoke"
    tasks = ["GridWorld-MarsRover-v0"]
    seeds = [0, 1, 2]            # or a count: seeds = 3
    steps = 20_000               # the budget of every run (optional: the task's default)
    tuning = ["results/highway-tune/runs"]     # optional (as in highway.toml): the runs its settings came from

    [settings]                   # RunConfig / learner keys for every run (e.g. the evaluation protocol)
    eval_episodes = 200

    [task_settings."GridWorld-MarsRover-v0"]   # per-task keys, over [settings]
    limit_margin = 0.3

    [algorithms.rcpo]
    limit = [0.01, 0.5]          # a list is swept: one run per value (several lists: their product)

    [algorithms.fixed]
    penalty = [0.03, 0.3, 3.0]

    [algorithms.unconstrained]

``log = "tensorboard"`` (or a list of formats) writes live logs beside each run's ``metrics.csv``
(`benchmark.logs`); like the output folder it is not part of any run's config, so it never changes a hash.

``tuning`` names folders (relative to the repository) of the tuning runs behind the suite's settings; the report
lists their tasks and seeds and checks that none of them shares a config hash or a seed with the suite's runs.
``diagnostics`` names folders of held-out runs that chose no setting (why a task misses a bar, say, on a task
that is not the tuning task); the report lists and checks them the same way, apart from the tuning runs.

``[[algorithms.fixed]]`` (an array of tables) gives one algorithm several tables, each swept on its own (e.g. the
paper's penalties with one shape and a few with another) instead of the product of all lists. A table may name its
own ``seeds`` over the suite's, and a ``variant`` to be its own row (a follow-up setting, on fresh seeds)::

    [[algorithms.rcpo]]          # the setting chosen first, on the suite's seeds

    [[algorithms.rcpo]]          # a follow-up setting chosen later on held-out seeds: label rcpo-margin0.7
    variant = "margin0.7"
    limit_margin = 0.7
    seeds = [5, 6, 7, 8, 9]

A table may also name its own ``tasks``, a subset of the suite's (a candidate setting tried on one robot only, as
in a per-robot tuning round)::

    [[algorithms.rcpo]]          # label rcpo-std0.5, on Humanoid only
    variant = "std0.5"
    init_std = 0.5
    tasks = ["Humanoid-Torque-v2"]

A peer library's runs beside ours on the same tasks (made by its own runner in its own environment, `benchmark.peers`)
are declared under ``[peers.<name>]`` (only ``omnisafe`` so far: `benchmark.peers.omnisafe.suite_configs` lists its
keys; ``tasks``, ``seeds`` and ``steps`` default to the suite's), so the report reads their folders and counts them in
the suite's runs; ``sweep`` leaves them to their runner (``python -m benchmark.peers.omnisafe --suite FILE``)::

    [peers.omnisafe]             # OmniSafe's RCPO, PPO-Lag and CPPO-PID, 3 seeds, the suite's tasks and steps
    algos = ["rcpo", "ppo-lag", "cppo-pid"]
    seeds = 3

Every run is checked with `benchmark.config.resolve` while the suite is read, so an unknown task or key, or a value
of the wrong type, is refused before any run starts, with the file, the key and the reason.
"""

from __future__ import annotations

import dataclasses
import itertools
import tomllib
from pathlib import Path
from typing import Any

import tasks
from baselines.registry import ALGORITHMS
from benchmark.config import ConfigError, RunConfig, resolve
from benchmark.logs import LOGGERS

TOP_LEVEL = {
    "name",
    "description",
    "tasks",
    "seeds",
    "steps",
    "settings",
    "task_settings",
    "algorithms",
    "tuning",
    "diagnostics",
    "log",
    "peers",
}


@dataclasses.dataclass(frozen=True)
class Suite:
    """A parsed suite: its name and the run configs it expands to (duplicates removed, order kept)."""

    name: str
    path: Path
    runs: tuple[RunConfig, ...]
    tuning: tuple[str, ...] = ()  # folders of the tuning runs, relative to the repository
    diagnostics: tuple[str, ...] = ()  # folders of held-out runs that chose no setting (kept apart from tuning)
    logs: tuple[str, ...] = ()  # live log formats of its runs (`benchmark.logs`); never in a config
    # A peer library's runs beside ours: its ``[peers.<name>]`` table, the suite's tasks, seeds and steps filled in
    # (expanded by the peer's module, e.g. `benchmark.peers.omnisafe.suite_runs`; made by its own runner).
    peers: dict[str, dict[str, Any]] = dataclasses.field(default_factory=dict)


def _peer_tables(data: dict[str, Any], tasks_: list[str], seeds: list[int], path: Path) -> dict[str, dict]:
    """Each ``[peers.<name>]`` table with the suite's ``tasks``, ``seeds`` and ``steps`` where it names none."""
    from benchmark.peers import PEERS

    peers = data.get("peers", {})
    if not isinstance(peers, dict):
        raise ConfigError(f"{path}: peers must be a table of peer tables (e.g. [peers.omnisafe])")
    budget = {"steps": data["steps"]} if "steps" in data else {}
    out = {}
    for name, table in peers.items():
        where = f"{path}: peers.{name}"
        if name not in PEERS:
            raise ConfigError(f"{where}: unknown peer (known: {', '.join(PEERS)})")
        if not isinstance(table, dict):
            raise ConfigError(f"{where} must be a table")
        own = table.get("tasks", tasks_)
        if not (isinstance(own, list) and own and all(t in tasks_ for t in own)):
            raise ConfigError(f"{where}: tasks={own!r} must be a non-empty list of the suite's tasks")
        out[name] = {**budget, **table, "tasks": own, "seeds": _seeds(table.get("seeds", seeds), where)}
    return out


def _seeds(value: Any, where: str) -> list[int]:
    if isinstance(value, int) and not isinstance(value, bool) and value > 0:
        return list(range(value))
    if isinstance(value, list) and value and all(isinstance(s, int) and not isinstance(s, bool) for s in value):
        return value
    raise ConfigError(f"{where}: seeds={value!r} must be a positive count or a non-empty list of ints")


def load_suite(path: Path | str) -> Suite:
    """Read and expand a suite file.

    Raises:
        ConfigError: for a malformed file, an unknown key, task or algorithm, or a bad value; the message names the
            file and the key.
    """
    path = Path(path)
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise ConfigError(f"suite file {path} does not exist") from None
    except IsADirectoryError:
        raise ConfigError(f"suite file {path} is a folder, not a suite file (TOML)") from None
    except UnicodeDecodeError as e:
        raise ConfigError(f"{path}: not a UTF-8 text file (byte {e.start}); a suite file is TOML") from None
    except OSError as e:
        raise ConfigError(f"suite file {path} cannot be read ({e.strerror})") from None
    except tomllib.TOMLDecodeError as e:
        raise ConfigError(f"{path}: not valid TOML: {e}") from None
    unknown = sorted(set(data) - TOP_LEVEL)
    if unknown:
        raise ConfigError(f"{path}: unknown key {unknown[0]!r} (allowed: {', '.join(sorted(TOP_LEVEL))})")
    for key in ("tasks", "algorithms"):
        if key not in data:
            raise ConfigError(f"{path}: missing key {key!r}")
    tasks_ = data["tasks"]
    if not (isinstance(tasks_, list) and tasks_ and all(isinstance(t, str) for t in tasks_)):
        raise ConfigError(f"{path}: tasks={tasks_!r} must be a non-empty list of task ids")
    seeds = _seeds(data.get("seeds", 1), str(path))
    settings = data.get("settings", {})
    task_settings = data.get("task_settings", {})
    for key, table in (("settings", settings), ("task_settings", task_settings), ("algorithms", data["algorithms"])):
        if not isinstance(table, dict):
            raise ConfigError(f"{path}: {key} must be a table")
    for task in task_settings:
        if task not in tasks_:
            raise ConfigError(f"{path}: task_settings.{task!r} names a task not in tasks")
    for task in tasks_:
        try:
            tasks.get_spec(task)
        except tasks.TaskError as e:
            raise ConfigError(f"{path}: tasks: {e}") from None
    for algo in data["algorithms"]:
        if algo not in ALGORITHMS:
            raise ConfigError(f"{path}: algorithms.{algo}: unknown algorithm (known: {', '.join(ALGORITHMS)})")
    budget = {"steps": data["steps"]} if "steps" in data else {}
    tuning, diagnostics = data.get("tuning", []), data.get("diagnostics", [])
    for key, folders in (("tuning", tuning), ("diagnostics", diagnostics)):
        if not (isinstance(folders, list) and all(isinstance(t, str) and t for t in folders)):
            raise ConfigError(f"{path}: {key}={folders!r} must be a list of folders (relative to the repository)")
    logs = data.get("log", [])
    logs = [logs] if isinstance(logs, str) else logs
    if not (isinstance(logs, list) and all(isinstance(x, str) for x in logs)):
        raise ConfigError(f'{path}: log={data["log"]!r} must be a log format or a list of them (e.g. "tensorboard")')
    unknown_logs = [x for x in logs if x not in LOGGERS]
    if unknown_logs:
        raise ConfigError(f"{path}: log={unknown_logs[0]!r}: unknown log format (allowed: {', '.join(LOGGERS)})")

    runs: list[RunConfig] = []
    seen: set[str] = set()
    entries = []  # (algo, where, table): `[[algorithms.<algo>]]` gives one algorithm several tables
    for algo, params in data["algorithms"].items():
        if isinstance(params, list):
            entries += [(algo, f"{path}: algorithms.{algo}[{i}]", t) for i, t in enumerate(params)]
        else:
            entries.append((algo, f"{path}: algorithms.{algo}", params))
    for task in tasks_:
        for algo, where, params in entries:
            if not isinstance(params, dict):
                raise ConfigError(f"{where} must be a table")
            if "tasks" in params:
                own_tasks = params["tasks"]
                if not (isinstance(own_tasks, list) and own_tasks and all(t in tasks_ for t in own_tasks)):
                    raise ConfigError(f"{where}: tasks={own_tasks!r} must be a non-empty list of the suite's tasks")
                if task not in own_tasks:
                    continue
            if "seeds" in params:
                own_seeds, seed_origin = _seeds(params["seeds"], where), f"{where}: seeds"
            else:
                own_seeds, seed_origin = seeds, f"{path}: seeds"
            params = {k: v for k, v in params.items() if k not in ("seeds", "tasks")}
            swept = {k: v for k, v in params.items() if isinstance(v, list)}
            for key, values in swept.items():
                if not values:
                    raise ConfigError(f"{where}.{key} is an empty list")
            fixed = {k: v for k, v in params.items() if k not in swept}
            for combo in itertools.product(*swept.values()):
                for seed in own_seeds:
                    overrides = {
                        **settings,
                        **task_settings.get(task, {}),
                        **budget,
                        **fixed,
                        **dict(zip(swept, combo, strict=True)),
                        "seed": seed,
                    }
                    origins = {
                        **{k: f"{path}: settings" for k in settings},
                        **{k: f"{path}: task_settings.{task!r}" for k in task_settings.get(task, {})},
                        **{k: f"{path}: {k}" for k in budget},
                        "seed": seed_origin,
                        **{k: where for k in params},
                    }
                    cfg = resolve(task, algo, overrides, source=where, origins=origins)
                    if cfg.config_hash not in seen:
                        seen.add(cfg.config_hash)
                        runs.append(cfg)
    peers = _peer_tables(data, tasks_, seeds, path)
    return Suite(
        name=str(data.get("name", path.stem)),
        path=path,
        runs=tuple(runs),
        tuning=tuple(tuning),
        diagnostics=tuple(diagnostics),
        logs=tuple(dict.fromkeys(logs)),
        peers=peers,
    )
