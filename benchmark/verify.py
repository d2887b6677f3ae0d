"""``rcpo-bench verify``: re-make a committed run from its manifest with this checkout and compare it, value by value.

A result set made over several sessions mixes commits (a sweep pinned to one commit, a follow-up row made from a
later one). A report may pool such runs only if the code they execute did not change their numbers in between.
That is checked here, not argued: the run a manifest describes is trained again, from the same config, by the
code checked out now, and its files are compared with the committed ones as text. Every metrics value but the wall
time, every evaluation episode and every summary value but the wall time must be equal, not close: a run is
deterministic given its config (tests/test_cli.py), so any difference means a change in what the run computes.
"""

from __future__ import annotations

import csv
import dataclasses
import math
from pathlib import Path
from typing import Any

import pandas as pd

import tasks
from benchmark.config import RunConfig, recorded_config
from benchmark.store import cpu_capability, float_class, read_manifest

TIMING = ("wall_s",)  # the one value two runs of one config may differ in


class NotARun(ValueError):
    """The folder holds no complete run to verify."""


def committed_config(directory: Path) -> tuple[RunConfig, dict[str, Any]]:
    """The `RunConfig` and manifest of the complete run in ``directory``.

    Raises:
        NotARun: if ``directory`` has no manifest, the run is not complete, or its config is not one this
            checkout can build (a field added or removed since), naming the folder.
    """
    manifest = read_manifest(directory)
    if manifest is None:
        raise NotARun(f"{directory}: no manifest.json (not a run folder)")
    if manifest.get("status") != "complete":
        raise NotARun(f"{directory}: status {manifest.get('status')!r}; only a complete run can be verified")
    fields = {f.name for f in dataclasses.fields(RunConfig)}
    config = manifest.get("config", {})
    unknown = sorted(set(config) - fields)
    if unknown:
        raise NotARun(f"{directory}: config keys {unknown} are not RunConfig fields of this checkout")
    cfg = recorded_config(config)
    if cfg.config_hash != manifest.get("config_hash"):
        raise NotARun(f"{directory}: config hashes to {cfg.config_hash}, manifest says {manifest.get('config_hash')}")
    return cfg, manifest


def _table(path: Path) -> pd.DataFrame:
    return pd.read_csv(path, dtype=str, keep_default_na=False)  # as text: equal means equal digits


def _same(x: Any, y: Any) -> bool:
    """Equal, counting two NaNs (a summary value a run could not measure, e.g. no episode ended) as equal."""
    return x == y or (isinstance(x, float) and isinstance(y, float) and math.isnan(x) and math.isnan(y))


def differences(committed: Path, remade: Path) -> list[str]:
    """What differs between two run folders of one config, ignoring the wall time; empty when nothing does."""
    out: list[str] = []
    a, b = read_manifest(committed) or {}, read_manifest(remade) or {}
    for key in ("config_hash", "env_steps"):
        if a.get(key) != b.get(key):
            out.append(f"manifest {key}: {a.get(key)!r} committed, {b.get(key)!r} re-made")
    sa, sb = ({k: v for k, v in (m.get("summary") or {}).items() if k not in TIMING} for m in (a, b))
    for key in sorted(set(sa) | set(sb)):
        if not _same(sa.get(key), sb.get(key)):
            out.append(f"summary {key}: {sa.get(key)!r} committed, {sb.get(key)!r} re-made")
    for name in ("metrics.csv", "eval.csv"):
        x, y = _table(committed / name), _table(remade / name)
        if list(x.columns) != list(y.columns) or len(x) != len(y):
            out.append(
                f"{name}: columns {list(x.columns)} × {len(x)} rows committed, {list(y.columns)} × {len(y)} re-made"
            )
            continue
        for column in (c for c in x.columns if c not in TIMING):
            unequal = x[column] != y[column]
            if unequal.any():
                i = int(unequal.to_numpy().argmax())
                out.append(
                    f"{name} {column}: {int(unequal.sum())} of {len(x)} rows differ, first row {i}: "
                    f"{x[column].iloc[i]} committed, {y[column].iloc[i]} re-made"
                )
    return out


def cpu_note(committed: dict[str, Any], remade: dict[str, Any]) -> str | None:
    """Why float results may differ for want of a code change: the two runs' CPU classes differ, or are unknown.

    torch's kernels reduce with the CPU's vector width, so one seed gives numbers that differ in the 8th digit (and
    then diverge) between, say, AVX-512 and AVX2, and between AMD and other CPUs of one capability
    (`benchmark.store.float_class`, `tests/test_golden.py`).
    """
    was, now = float_class(committed), float_class(remade)
    if was is None:
        return f"the committed run recorded no CPU capability (this one ran on {now}): if they differ, so do floats"
    if was != now:
        return f"made on CPU class {was}, re-made on {now}: float rounding differs between them"
    return None


def task_changed(cfg: RunConfig) -> str | None:
    """Why this checkout's definition of the run's task differs from the one the run recorded, or None."""
    now = tasks.get_spec(cfg.task).definition()
    if now != cfg.task_spec:
        keys = sorted(k for k in set(now) | set(cfg.task_spec) if now.get(k) != cfg.task_spec.get(k))
        return f"the task's definition changed since the run ({', '.join(keys)})"
    return None


RECORD_COLUMNS = (
    "run",
    "config_hash",
    "made_at",
    "remade_at",
    "remade_dirty",
    "verdict",
    "differences",
    "wall_s",
    "remade_wall_s",
    "remade_end_time",
    "remade_platform",
    "remade_cpu",
)


def record(path: Path, run: Path, committed: dict[str, Any], remade: dict[str, Any], found: list[str]) -> None:
    """Append one verification to the CSV ``path`` (written with its header when new), so a report can cite it.

    Args:
        path: the record file, e.g. ``<result set>/verified.csv``, committed beside the runs it vouches for.
        run: the committed run folder, as given.
        committed: the committed run's manifest.
        remade: the re-made run's manifest (its commit and dirty flag say what code re-made it).
        found: `differences` between them.
    """
    path = Path(path)
    new = not path.exists()
    if not new:
        _upgrade(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    with path.open("a", newline="") as f:
        w = csv.writer(f)
        if new:
            w.writerow(RECORD_COLUMNS)
        w.writerow(
            [
                Path(run).as_posix(),
                committed["config_hash"],
                committed.get("commit"),
                remade.get("commit"),
                remade.get("dirty"),
                "different" if found else "same",
                len(found),
                committed.get("wall_s"),
                remade.get("wall_s"),
                remade.get("end_time"),
                remade.get("platform"),
                cpu_capability(remade),
            ]
        )


def check_record(path: Path) -> list[list[str]]:
    """The rows of an existing record file, header first, checked before a run is re-made to be appended to it.

    Raises:
        ValueError: if the file's header is not `RECORD_COLUMNS` or a leading part of it (a record made before the
            last columns existed), naming both.
    """
    with Path(path).open(newline="") as f:
        rows = list(csv.reader(f))
    header = tuple(rows[0]) if rows else ()
    if not header or header != RECORD_COLUMNS[: len(header)]:
        raise ValueError(f"{path}: header {list(header)} is not a verification record's {list(RECORD_COLUMNS)}")
    return rows


def _upgrade(path: Path) -> None:
    """Rewrite a record made before its last columns existed with today's header, those cells left empty.

    Where an older row was re-made (the platform, the CPU) was not written down, so it stays unknown, not guessed.
    """
    rows = check_record(path)
    if tuple(rows[0]) == RECORD_COLUMNS:
        return
    header = rows[0]
    pad = [""] * (len(RECORD_COLUMNS) - len(header))
    with path.open("w", newline="") as f:
        csv.writer(f).writerows([list(RECORD_COLUMNS), *(row + pad for row in rows[1:])])
