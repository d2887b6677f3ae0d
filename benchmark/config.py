"""Run configuration: typed, validated, merged in the order defaults < task < suite < CLI, and hashed.

A run is named by its *semantic* config (task, algorithm, hyperparameters, budget, seed) with types normalised;
output paths and worker counts never enter the hash, so the same run always lands in the same directory.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
import re
import tomllib
import types
import typing
from collections.abc import Mapping
from typing import Any

import tasks
from baselines import registry
from baselines.learner import MAX_ENV_COPIES, ParamError
from baselines.multipliers import CENTERED_SCALES, LEARNING_SETTINGS, PENALTY_SHAPES, PenaltyShape
from tasks.registry import hyperparameters, observation_action_spaces
from tasks.seeding import SEED_SCHEME, SEED_SCHEMES

VARIANT = re.compile(r"[A-Za-z0-9][A-Za-z0-9._]*")


class ConfigError(ValueError):
    """Bad configuration: the message names the key, the bad value and what is allowed."""


@dataclasses.dataclass
class RunConfig:
    """Settings of one run (the learner's own hyperparameters live in ``learner_params``).

    Attributes:
        task: registered task id.
        algo: algorithm, a name of `baselines.registry.ALGORITHMS` (``rcpo``, ``pid``, ``fixed``, ...).
        seed: the root of the run's seed tree (`tasks.seeding`): every random stream of the run (each env copy of
            training and of evaluation, the network initialisation, exploration, sampled actions) derives from it.
        steps: training budget in env steps.
        limit: α of the constraint ``J_C ≤ α`` (default: the task's).
        penalty: the frozen λ of ``fixed``.
        multiplier_lr: η_λ of the learned rules ``rcpo`` and ``lagrange`` (slow timescale).
        multiplier_lr_relative: if true, ``multiplier_lr`` is relative to the limit: η_λ = multiplier_lr / α, so the
            step in λ is proportional to the *relative* violation (Ĵ_C − α)/α and one setting serves very different
            limits (the Mars rover's α = 0.01 and α = 0.5).
        limit_margin: ``rcpo`` drives Ĵ_C toward the tightened target α·(1 − limit_margin) instead of α. The
            Lagrangian fixed point lies on the boundary J_C = α, so without a margin the last iterate ends on the
            wrong side about half the time; feasibility is always judged against α itself.
        multiplier_init: λ at the start of ``rcpo`` (the paper starts at 0).
        multiplier_max: λ_max, the upper end of the projection of ``rcpo``.
        multiplier_lr_decay: if true, η_λ of ``rcpo`` decays over the budget as η_λ · (1 − t/T)²
            (`baselines.multipliers.RCPOMultiplier`). In the hash only when true, so the runs made before it keep
            theirs.
        learner: a name of `baselines.registry.LEARNERS` (default: the task's).
        eval_episodes: Monte-Carlo evaluation episodes of the final policy (``eval.csv``), at least 1.
        penalty_shape: ``classic``, the paper's ``r − λ·c``; for ``mean`` constraints only, ``lagrangian``,
            ``r − λ·(c − α)``, whose episode sum is the constraint's Lagrangian, or ``centered``, ``r − κ·(c − J̄)``
            centred at the policy's own average cost J̄, whose gradient is the constraint's
            (`baselines.multipliers.PenaltyShape`).
        centered_scale: κ of the ``centered`` shape: ``lambda`` (κ = λ) or ``inverse_length`` (κ = λ / Ê[L]). In the
            hash only when the shape is ``centered``, so the runs made before it keep theirs.
        learner_params: hyperparameters of the learner, over its defaults and the task's.
        algo_params: the algorithm's own parameters (its ``Params``, e.g. the PID gains); left out of the hash
            when empty, so adding the field kept the hashes of the runs made before it.
        variant: a name appended to the method's label (``rcpo-margin0.7``), so one result set can hold a second
            setting of one method as its own row (a follow-up tuned on held-out seeds after a first sweep) instead
            of pooling it with the first. A name, not a setting: never in the hash.
        seed_scheme: the version of the seed tree (`tasks.seeding.SEED_SCHEME`). In the hash unless it is 1, the
            scheme of the runs made before the field (``copy i`` seeded ``seed + i``), so their hashes are kept and
            `benchmark.verify` can still re-make them; a sweep never reuses one for a run of the current scheme.
        task_spec: the task's definition the run was made with (`tasks.registry.TaskSpec.definition`: entry
            points, env kwargs, constraint, default limit, time limit), filled in by `resolve`. It is in the hash,
            so changing a task's definition makes new runs instead of reusing those of the old task.
    """

    task: str
    algo: str
    seed: int = 0
    steps: int = 1_000_000
    limit: float | None = None
    penalty: float | None = None
    multiplier_lr: float = 0.1
    multiplier_lr_relative: bool = False
    limit_margin: float = 0.0
    multiplier_init: float = 0.0
    multiplier_max: float = 100.0
    multiplier_lr_decay: bool = False
    learner: str | None = None
    eval_episodes: int = 1000
    penalty_shape: str = "classic"
    centered_scale: str = "lambda"
    learner_params: dict[str, Any] = dataclasses.field(default_factory=dict)
    task_spec: dict[str, Any] = dataclasses.field(default_factory=dict)
    algo_params: dict[str, Any] = dataclasses.field(default_factory=dict)
    variant: str = ""
    seed_scheme: int = SEED_SCHEME

    # Fields added after runs were committed, at the value that leaves a run as it was (or unread: None): left out
    # of the config hash there, so those runs keep their hashes. A learner's own: ``Config.HASH_OMITTED_DEFAULTS``.
    HASH_OMITTED_DEFAULTS: typing.ClassVar[dict[str, Any]] = {"multiplier_lr_decay": False, "seed_scheme": 1}

    @property
    def label(self) -> str:
        """The method label in paths and tables: ``rcpo``, ``fixed-0.1``, ``scripted-gap``, ``rcpo-margin0.7``.

        An algorithm's own label (`baselines.multipliers.Algorithm.label`), then ``-<variant>`` when named.
        """
        base = registry.algorithm(self.algo).label(self)
        return f"{base}-{self.variant}" if self.variant else base

    def semantic(self) -> dict[str, Any]:
        """The config that defines the run's outcome, with types normalised (what the hash covers)."""
        d = dataclasses.asdict(self)
        del d["variant"]  # a name for tables and paths, not an input of the run
        d["learner_params"] = dict(sorted(d["learner_params"].items()))
        if self.learner:  # fields added to a learner later, at the value of the runs made before them
            omitted = getattr(registry.learner(self.learner).Config, "HASH_OMITTED_DEFAULTS", {})
            for key, value in omitted.items():
                if d["learner_params"].get(key, value) == value:
                    d["learner_params"].pop(key, None)
        algorithm = registry.algorithm(self.algo)
        if not algorithm.trains:  # nothing is trained: only the task, the seed and the evaluation matter
            d.update(learner=None, learner_params={}, steps=None, penalty_shape=None)
        if d["penalty_shape"] != "centered":  # read by the centred shape only: older runs keep their hashes
            del d["centered_scale"]
        d.update({k: None for k in LEARNING_SETTINGS if k not in algorithm.reads})  # settings the rule never reads
        if d["algo_params"]:
            d["algo_params"] = dict(sorted(d["algo_params"].items()))
        else:
            del d["algo_params"]
        for key, value in self.HASH_OMITTED_DEFAULTS.items():
            if d.get(key) in (value, None):
                d.pop(key, None)
        return d

    @property
    def multiplier_learning_rate(self) -> float:
        """The η_λ actually used (``multiplier_lr``, divided by α when ``multiplier_lr_relative``)."""
        return self.multiplier_lr / self.limit if self.multiplier_lr_relative else self.multiplier_lr

    @property
    def penalty_rule(self) -> PenaltyShape:
        """The shape of the penalised reward ``r − κ·(c − b)`` (`baselines.multipliers.PenaltyShape`).

        RCPO and a fixed penalty of the same shape use the same offset: α itself for ``lagrangian`` (a margin moves
        only λ's target), the policy's own average cost for ``centered``, so the two differ in the multiplier alone.
        """
        length = float(self.task_spec.get("max_episode_steps", 1))
        return PenaltyShape(self.penalty_shape, float(self.limit), self.centered_scale, length)

    @property
    def multiplier_target(self) -> float:
        """The value RCPO drives the constraint estimate to: α·(1 − limit_margin)."""
        return self.limit * (1.0 - self.limit_margin)

    @property
    def config_hash(self) -> str:
        """First 10 hex digits of the SHA-256 of the canonical JSON of `semantic`."""
        blob = json.dumps(self.semantic(), sort_keys=True, separators=(",", ":"))
        return hashlib.sha256(blob.encode()).hexdigest()[:10]


def recorded_config(config: Mapping[str, Any]) -> RunConfig:
    """The `RunConfig` of a manifest's ``config`` (`RunConfig.semantic`).

    A config without ``seed_scheme`` was recorded before the scheme was: its runs used scheme 1 (`tasks.seeding`).
    """
    return RunConfig(**{"seed_scheme": 1, **config})


_NOT_SETTABLE = ("task", "algo", "learner_params", "task_spec", "algo_params")
_RUN_TYPES = {k: v for k, v in typing.get_type_hints(RunConfig).items() if k not in _NOT_SETTABLE}


def coerce(key: str, value: Any, field_type, source: str = "") -> Any:
    """Check ``value`` against a field type (an int is accepted for a float); raise `ConfigError` naming the key."""
    args = typing.get_args(field_type) if isinstance(field_type, types.UnionType) else (field_type,)
    allowed = tuple(a for a in args if a is not type(None))
    where = f"{source}: " if source else ""
    if value is None and type(None) in args:
        return None
    if bool in allowed and isinstance(value, bool):
        return value
    if int in allowed and isinstance(value, int) and not isinstance(value, bool):
        return value
    if float in allowed and isinstance(value, int | float) and not isinstance(value, bool):
        if not math.isfinite(value):
            raise ConfigError(f"{where}{key}={value!r} must be finite")
        return float(value)
    if str in allowed and isinstance(value, str):
        return value
    names = " or ".join(t.__name__ for t in allowed)
    raise ConfigError(f"{where}{key}={value!r} has type {type(value).__name__}, expected {names}")


def parse_value(text: str) -> Any:
    """Parse a ``--set`` value as a TOML value (``1e-3``, ``true``, ``"x"``), else keep it as a bare string."""
    try:
        return tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        return text


def parse_sets(items: list[str]) -> dict[str, Any]:
    """Turn ``["KEY=VALUE", ...]`` into a dict; raise `ConfigError` for an item without ``=`` or an empty key."""
    out = {}
    for item in items:
        key, sep, value = item.partition("=")
        if not sep or not key.strip():
            raise ConfigError(f"malformed --set {item!r}: expected KEY=VALUE, e.g. --set penalty=1.0")
        out[key.strip()] = parse_value(value.strip())
    return out


def resolve(
    task: str,
    algo: str,
    overrides: Mapping[str, Any] | None = None,
    source: str = "--set",
    origins: Mapping[str, str] | None = None,
) -> RunConfig:
    """Build and validate the full config of a run: defaults < task (``TaskSpec``) < ``overrides``.

    Each override key is a `RunConfig` field, a hyperparameter of the run's learner or a parameter of its
    algorithm (the ``Params`` of its plug-in).

    Args:
        task: registered task id.
        algo: multiplier rule.
        overrides: settings over the task's.
        source: where the overrides come from, named in errors (``--set``, a suite file's table).
        origins: per key, where it comes from when that is not ``source`` (e.g. ``steps`` from ``--steps``).

    Raises:
        ConfigError: for an unknown task, algorithm, learner or key, a value of the wrong type, or a bad value; the
            message names where the bad key came from.
    """
    try:
        spec = tasks.get_spec(task)
    except tasks.TaskError as e:
        raise ConfigError(str(e)) from None
    if algo not in registry.ALGORITHMS:
        raise ConfigError(f"unknown algorithm {algo!r} (known: {', '.join(registry.ALGORITHMS)})")
    algorithm = registry.algorithm(algo)
    overrides = dict(overrides or {})
    learner = {**spec.run_params, **overrides}.get("learner", spec.learner)
    # The spec's run settings are its default learner's; another learner takes its own from the data file.
    run_params = spec.run_params if learner == spec.learner else hyperparameters(task, learner)[0]
    known = {**{k: f"task {task}" for k in run_params}, **{k: source for k in overrides}, **(origins or {})}

    def where(key: str) -> str:
        return known.get(key, source)

    if learner not in registry.LEARNERS:
        known_learners = ", ".join(registry.LEARNERS)
        raise ConfigError(f"{where('learner')}: unknown learner {learner!r} (known: {known_learners})")
    learner_cls = registry.learner(learner)
    obs_space, act_space = observation_action_spaces(task)
    needs = learner_cls.check_spaces(obs_space, act_space)
    if needs is not None:
        raise ConfigError(f"{where('learner')}: learner {learner!r} {needs}; {task} has {obs_space} / {act_space}")
    merged = {**run_params, **overrides}
    learner_fields = typing.get_type_hints(learner_cls.Config)
    algo_fields = typing.get_type_hints(algorithm.Params) if algorithm.Params is not None else {}
    run_kwargs: dict[str, Any] = {"learner": learner}
    learner_params: dict[str, Any] = {}
    algo_params: dict[str, Any] = {}
    # The spec's hyperparameters are its default learner's; another learner takes its own from the data file.
    task_learner_params = spec.learner_params if learner == spec.learner else hyperparameters(task, learner)[1]
    for key, value in task_learner_params.items():
        learner_params[key] = coerce(key, value, learner_fields[key], f"task {task}")
    for key, value in merged.items():
        if key == "learner":
            continue
        if key in _RUN_TYPES:
            run_kwargs[key] = coerce(key, value, _RUN_TYPES[key], where(key))
        elif key in learner_fields:
            learner_params[key] = coerce(key, value, learner_fields[key], where(key))
        elif key in algo_fields:
            algo_params[key] = coerce(key, value, algo_fields[key], where(key))
        else:
            allowed = sorted([*_RUN_TYPES, *learner_fields, *algo_fields])
            raise ConfigError(
                f"{where(key)}: unknown key {key!r} for learner {learner!r} (allowed: {', '.join(allowed)}; "
                "rcpo-bench run --help lists them)"
            )
    cfg = RunConfig(task=task, algo=algo, learner_params=learner_params, task_spec=spec.definition(), **run_kwargs)
    if cfg.limit is None:
        cfg.limit = float(spec.limit)
    _validate(cfg, algorithm, learner_cls, where)
    # Resolve the learner's full hyperparameters, so the manifest and the hash show every value used; the
    # algorithm's likewise, when it has parameters.
    cfg.learner_params = dataclasses.asdict(_build(learner_cls.Config, learner_params, where, source))
    if algorithm.Params is not None:
        cfg.algo_params = dataclasses.asdict(_build(algorithm.Params, algo_params, where, source))
    try:
        algorithm.check(cfg)
    except ValueError as e:
        raise ConfigError(f"{source}: {e}") from None
    return cfg


def _build(cls: type, params: dict[str, Any], where, source: str):
    """``cls(**params)``, its own validation's error as a `ConfigError` naming where the bad key came from."""
    try:
        return cls(**params)
    except ParamError as e:
        raise ConfigError(f"{where(e.key)}: {e}") from None
    except ValueError as e:  # checks of combinations of keys
        raise ConfigError(f"{source}: {e}") from None


def settable_keys() -> dict[str, dict[str, str]]:
    """The ``--set`` keys: the run settings (``run``), each learner's hyperparameters and each algorithm's own."""

    def names(hints: dict[str, Any]) -> dict[str, str]:
        return {k: getattr(t, "__name__", str(t)).replace("NoneType", "None") for k, t in hints.items()}

    keys = {"run": names(_RUN_TYPES)}
    keys["run"]["learner"] = " | ".join(registry.LEARNERS)
    for name in registry.LEARNERS:
        keys[name] = names(typing.get_type_hints(registry.learner(name).Config))
    for name in registry.ALGORITHMS:
        params = registry.algorithm(name).Params
        if params is not None:
            keys[name] = names(typing.get_type_hints(params))
    return keys


def _validate(cfg: RunConfig, algorithm, learner_cls, where) -> None:
    checks = [
        (cfg.limit >= 0, "limit", cfg.limit, "must be >= 0"),
        (cfg.seed >= 0, "seed", cfg.seed, "must be >= 0"),
        (cfg.seed_scheme in SEED_SCHEMES, "seed_scheme", cfg.seed_scheme, f"must be one of {SEED_SCHEMES}"),
        (cfg.steps > 0, "steps", cfg.steps, "must be > 0"),
        (cfg.eval_episodes >= 1, "eval_episodes", cfg.eval_episodes, "must be >= 1"),
        (
            cfg.eval_episodes <= MAX_ENV_COPIES,
            "eval_episodes",
            cfg.eval_episodes,
            f"must be at most {MAX_ENV_COPIES} (one evaluation env copy per episode)",
        ),
        (cfg.multiplier_lr >= 0, "multiplier_lr", cfg.multiplier_lr, "must be >= 0"),
        (0 <= cfg.limit_margin < 1, "limit_margin", cfg.limit_margin, "must be in [0, 1)"),
        (cfg.multiplier_max > 0, "multiplier_max", cfg.multiplier_max, "must be > 0"),
        (
            0 <= cfg.multiplier_init <= cfg.multiplier_max,
            "multiplier_init",
            cfg.multiplier_init,
            f"must be in [0, multiplier_max={cfg.multiplier_max:g}]",
        ),
    ]
    for ok, key, value, why in checks:
        if not ok:
            raise ConfigError(f"{where(key)}: {key}={value!r} {why}")
    if cfg.variant and not algorithm.learned:
        rules = ", ".join(n for n in registry.ALGORITHMS if registry.algorithm(n).learned)
        raise ConfigError(
            f"{where('variant')}: variant={cfg.variant!r} names a second setting of a learned multiplier rule "
            f"({rules}), not of {cfg.algo!r}"
        )
    if cfg.variant and not VARIANT.fullmatch(cfg.variant):
        raise ConfigError(
            f"{where('variant')}: variant={cfg.variant!r} must be letters, digits, '.' and '_' (it ends the label and "
            "names a folder), e.g. 'margin0.7'"
        )
    if cfg.penalty_shape not in PENALTY_SHAPES:
        allowed = ", ".join(PENALTY_SHAPES)
        raise ConfigError(f"{where('penalty_shape')}: penalty_shape={cfg.penalty_shape!r} must be one of {allowed}")
    if cfg.penalty_shape != "classic" and tasks.get_spec(cfg.task).constraint != "mean":
        constraint = tasks.get_spec(cfg.task).constraint
        raise ConfigError(
            f"{where('penalty_shape')}: penalty_shape={cfg.penalty_shape!r} is defined for mean constraints; "
            f"{cfg.task}'s is {constraint!r}"
        )
    if cfg.centered_scale not in CENTERED_SCALES:
        allowed = ", ".join(CENTERED_SCALES)
        raise ConfigError(f"{where('centered_scale')}: centered_scale={cfg.centered_scale!r} must be one of {allowed}")
    if "multiplier_lr_relative" in algorithm.reads and cfg.multiplier_lr_relative:
        if cfg.limit <= 0:
            where_ = where("multiplier_lr_relative")
            raise ConfigError(f"{where_}: multiplier_lr_relative=true needs limit > 0, got limit={cfg.limit!r}")
        if not math.isfinite(cfg.multiplier_learning_rate):
            raise ConfigError(
                f"{where('multiplier_lr')}: multiplier_lr={cfg.multiplier_lr!r} is too large: with "
                f"multiplier_lr_relative=true the step η_λ = multiplier_lr / limit = {cfg.multiplier_lr:g} / "
                f"{cfg.limit:g} overflows; it must be finite"
            )
    if algorithm.penalty not in learner_cls.penalties:
        able = [n for n in registry.LEARNERS if algorithm.penalty in registry.learner(n).penalties]
        raise ConfigError(
            f"algorithm {cfg.algo!r} needs a learner with a {algorithm.penalty} penalty ({', '.join(able)}), "
            f"not {cfg.learner!r}"
        )
    if "penalty" in algorithm.reads:
        if cfg.penalty is None:
            raise ConfigError(f"algorithm {cfg.algo!r} needs a penalty: --set penalty=x (x >= 0)")
        if cfg.penalty < 0:
            raise ConfigError(f"{where('penalty')}: penalty={cfg.penalty!r} must be >= 0")
    elif cfg.penalty is not None:
        readers = [n for n in registry.ALGORITHMS if "penalty" in registry.algorithm(n).reads]
        raise ConfigError(
            f"{where('penalty')}: penalty={cfg.penalty!r} applies only to algorithm {' or '.join(map(repr, readers))}, "
            f"not {cfg.algo!r}"
        )
