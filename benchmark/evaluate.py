"""``rcpo-bench evaluate``: re-score a run from its saved weights, without training, and compare with its eval.csv.

A complete run folder holds its final policy's weights (``model.pt``, no optimizer state). The policy is rebuilt
from them by the run's learner (`baselines.learner.Learner.load`), from the config its manifest records
(`benchmark.config.recorded_config`), and evaluated by the runner's own evaluation (`benchmark.runner.write_evaluation`:
the same seed streams, modes and rows). The rows are compared with the run's ``eval.csv`` as bytes: a run is
deterministic given its config and weights, so any difference means the weights, the evaluation code or the task
changed since the run (or the CPU class: `benchmark.store.float_class`).

Runs of an algorithm that trains nothing (``do-nothing``, ``scripted``) have no weights: their policy is rebuilt
from the config alone.
"""

from __future__ import annotations

import dataclasses
import itertools
import pickle
from pathlib import Path

from baselines import registry
from baselines.learner import MODEL_FILE, Policy
from benchmark.config import RunConfig
from benchmark.store import DamagedRun, check_file, cpu_info

EVAL_FILE = "eval.csv"


class NotEvaluable(ValueError):
    """The folder holds no run that can be re-scored (no complete run, no weights, an unknown task); names it."""


@dataclasses.dataclass(frozen=True)
class Rescored:
    """The outcome of re-scoring a run.

    Attributes:
        difference: the first line that differs from the run's ``eval.csv``, or None when the files are identical.
        notes: where they differ, what may explain it besides the code: the task's definition changed since the run
            (`benchmark.verify.task_changed`), or another class of CPU (`benchmark.verify.cpu_note`).
    """

    difference: str | None
    notes: tuple[str, ...] = ()

    @property
    def identical(self) -> bool:
        """Whether the re-scored ``eval.csv`` is the run's, byte for byte."""
        return self.difference is None


def final_policy(directory: Path, cfg: RunConfig, manifest: dict) -> Policy:
    """The run's final policy: its learner's `load` of ``model.pt``, or the untrained policy of its algorithm.

    Raises:
        NotEvaluable: if the weights are missing, differ from the manifest's record of them, are not recorded by a
            manifest that records its files, or cannot be loaded; naming the folder.
    """
    directory = Path(directory)
    algorithm = registry.algorithm(cfg.algo)
    if not algorithm.trains:
        return algorithm.untrained_policy(cfg)
    if not (directory / MODEL_FILE).is_file():
        raise NotEvaluable(f"{directory}: no {MODEL_FILE} (the run's weights were not kept); nothing to re-score")
    records = manifest.get("files")
    if isinstance(records, dict):  # manifests from before files were recorded cannot vouch for the weights
        if MODEL_FILE not in records:
            raise NotEvaluable(f"{directory / MODEL_FILE}: not a file of the run (its manifest does not record it)")
        try:
            check_file(directory, MODEL_FILE, records[MODEL_FILE])
        except DamagedRun as e:
            raise NotEvaluable(str(e)) from None
    try:
        return registry.make_learner(cfg.learner, cfg.learner_params).load(directory, cfg.task)
    except (RuntimeError, KeyError, OSError, pickle.UnpicklingError) as e:  # torch's errors for a file it cannot use
        raise NotEvaluable(f"{directory / MODEL_FILE}: cannot be loaded ({type(e).__name__}: {e})") from None


def first_difference(committed: Path, rescored: Path) -> str | None:
    """The first line in which two ``eval.csv`` files differ, as one line of text; None if they are identical."""
    a, b = Path(committed).read_bytes(), Path(rescored).read_bytes()
    if a == b:
        return None
    pairs = enumerate(itertools.zip_longest(a.splitlines(keepends=True), b.splitlines(keepends=True)), start=1)
    number, lines = next((n, pair) for n, pair in pairs if pair[0] != pair[1])  # unequal bytes: some line differs
    shown = [repr(v.decode(errors="replace")) if v is not None else "(no line)" for v in lines]
    return f"line {number} of {EVAL_FILE} differs: the run's {shown[0]}, re-scored {shown[1]}"


def rescore(directory: Path, out: Path) -> Rescored:
    """Re-score the complete run in ``directory`` from its weights: write its evaluation to ``out``, compare.

    Raises:
        NotEvaluable: if the folder holds no complete run of a config this checkout builds (`verify.committed_config`),
            its task or learner is unknown, it has no ``eval.csv``, or its weights cannot be used (`final_policy`).
    """
    import tasks
    from benchmark.runner import write_evaluation
    from benchmark.verify import committed_config, cpu_note, task_changed

    directory = Path(directory)
    try:
        cfg, manifest = committed_config(directory)
    except ValueError as e:  # NotARun, DamagedRun, and an unknown algorithm in the recorded config
        message = str(e)
        raise NotEvaluable(message if message.startswith(str(directory)) else f"{directory}: {message}") from None
    try:
        spec = tasks.get_spec(cfg.task)
        learner = cfg.learner or spec.learner  # an untrained run records no learner
        # γ weighs only the episodes' discounted cost, a summary value eval.csv does not hold.
        gamma = registry.make_learner(learner, cfg.learner_params).config.gamma
    except ValueError as e:  # an unknown task or learner, a learner setting this checkout refuses
        raise NotEvaluable(f"{directory}: {e}") from None
    if not (directory / EVAL_FILE).is_file():
        raise NotEvaluable(f"{directory}: no {EVAL_FILE} to compare with")
    if not isinstance(manifest.get("env_steps"), int):
        raise NotEvaluable(f"{directory / 'manifest.json'}: complete, but without env_steps")
    policy = final_policy(directory, cfg, manifest)
    write_evaluation(Path(out), cfg, policy, gamma, manifest["env_steps"])
    difference = first_difference(directory / EVAL_FILE, Path(out))
    if difference is None:
        return Rescored(None)
    notes = (task_changed(cfg), cpu_note(manifest, {"cpu": cpu_info()}))
    return Rescored(difference, tuple(note for note in notes if note))
