"""``rcpo-bench report --gallery``: what the methods' final policies do, side by side in one short GIF per table.

Per (task, limit) table of the summary: one evaluation episode (`benchmark.render`, the evaluation's first seed) of
the median seed of RCPO (``rcpo``), of the best feasible fixed penalty (the ✓ ``fixed-*`` row with the highest mean
return, `benchmark.methods.method_rows`) and of ``unconstrained``. The median seed is the one whose score (the
table's return column) is the median over the method's seeds, the lower of the two middle ones for an even count.
Shorter episodes hold their last frame while the others go on. A chosen run whose folder has no weights (result
sets committed before weights were kept) is named in one line and skipped.

The GIFs go to ``gallery/`` beside ``REPORT.md`` with an index, ``gallery/gallery.json``, from which the report's
Gallery section is written (also when the report is rebuilt from its tables without ``--gallery``).
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pandas as pd

from benchmark.aggregate import return_column
from benchmark.methods import groups, method_rows, rcpo_row

FOLDER = "gallery"
INDEX = "gallery.json"
ROLES = ("rcpo", "best feasible fixed penalty", "unconstrained")
MAX_FRAMES = 60  # frames per panel at most: a 1000-step robot episode is shown at every 17th step
PANEL_WIDTH = 240  # pixels of one method's panel
GAP = 4  # pixels between panels


def median_seed(group: pd.DataFrame, label: str) -> int:
    """The seed of ``label`` in a table's rows whose score is the median (the lower middle one for an even count)."""
    rows = group[group["label"] == label]
    ordered = rows.assign(_score=rows[return_column(group)]).sort_values(["_score", "seed"])
    return int(ordered["seed"].iloc[(len(ordered) - 1) // 2])


def picks(summary: pd.DataFrame) -> list[dict]:
    """Per (task, limit): the runs the gallery shows, ``{task, limit, name, panels: [{role, label, seed, hash}]}``."""
    several = summary.groupby("task")["limit"].nunique().to_dict()
    out = []
    for task, limit, group in groups(summary):
        rows = method_rows(group)
        fixed = [r for r in rows if r.label.startswith("fixed-") and r.mark == "feasible"]
        labels = {
            "rcpo": rcpo_row(group["label"]),
            "best feasible fixed penalty": max(fixed, key=lambda r: r.ret.estimate).label if fixed else None,
            "unconstrained": "unconstrained",
        }
        panels = []
        for role in ROLES:
            label = labels[role]
            if label is None or label not in set(group["label"]):
                continue
            seed = median_seed(group, label)
            row = group[(group["label"] == label) & (group["seed"] == seed)].iloc[0]
            panels.append({"role": role, "label": label, "seed": seed, "hash": str(row["config_hash"])})
        name = task if several[task] == 1 else f"{task}-alpha{limit:g}"
        if panels:
            out.append({"task": task, "limit": limit, "name": name, "panels": panels})
    return out


def _stride(directory: Path) -> int:
    """Keep every n-th frame so the run's longest evaluation episode would give at most `MAX_FRAMES` frames.

    The drawn episode is not known before it is drawn (a twin simulator's, or new draws of a stochastic policy), so
    the bound is the longest episode the evaluation saw.
    """
    longest = int(pd.read_csv(directory / "eval.csv")["length"].max())
    return max(1, math.ceil(longest / MAX_FRAMES))


def _side_by_side(panels: list[list[np.ndarray]]) -> list[np.ndarray]:
    """One frame per step of the longest panel; a finished panel holds its last frame."""
    height = max(p[0].shape[0] for p in panels)
    frames = []
    for t in range(max(len(p) for p in panels)):
        row = []
        for p in panels:
            frame = p[min(t, len(p) - 1)]
            pad = np.full((height - frame.shape[0], *frame.shape[1:]), 24, dtype=np.uint8)
            row += [np.concatenate([frame, pad]), np.full((height, GAP, 3), 255, dtype=np.uint8)]
        frames.append(np.concatenate(row[:-1], axis=1))
    return frames


def build(summary: pd.DataFrame, runs: Path | None, out: Path) -> dict:
    """Render the gallery of ``summary``'s runs under ``runs`` into ``out/gallery``; write and return its index.

    Raises:
        benchmark.render.RenderError: when a chosen run cannot be drawn for another reason than missing weights
            (no GL backend, the render extra not installed).
    """
    from benchmark.render import GIF_FPS, RenderError, render_run, write_video

    folder = Path(out) / FOLDER
    folder.mkdir(parents=True, exist_ok=True)
    index: dict = {"gifs": [], "skipped": []}
    for pick in picks(summary):
        panels, shown, notes = [], [], set()
        for panel in pick["panels"]:
            directory = None if runs is None else Path(runs) / pick["task"] / panel["label"]
            directory = None if directory is None else directory / f"{panel['hash']}-s{panel['seed']}"
            where = f"{pick['task']} {panel['label']} seed {panel['seed']}"
            if directory is None or not (directory / "manifest.json").exists():
                index["skipped"].append(f"{where}: no run folder")
                continue
            try:
                title = f"{panel['label']} · seed {panel['seed']}"
                every = _stride(directory)
                drawn = render_run(directory, 1, every=every, title=title, width=PANEL_WIDTH)
            except RenderError as e:
                if "no model.pt" not in str(e):
                    raise
                index["skipped"].append(f"{where}: no weights (model.pt)")
                continue
            panels.append(drawn.frames)
            notes.update([drawn.note] if drawn.note else [])
            (episode,) = drawn.episodes
            shown.append(
                {**panel, "return": episode.ret, "cost": episode.cost, "length": episode.length, "every": every}
            )
        if not panels:
            continue
        path = write_video(folder / f"{pick['name']}.gif", _side_by_side(panels), min(drawn.fps, GIF_FPS))
        gif = {"task": pick["task"], "limit": pick["limit"], "file": path.name, "panels": shown}
        index["gifs"].append({**gif, "notes": sorted(notes)})
    (folder / INDEX).write_text(json.dumps(index, indent=1) + "\n")
    return index


def panels_text(panels: list[dict]) -> str:
    """The methods of one GIF in the order shown, each with its seed: ``rcpo (seed 6), fixed-1 (seed 5, ...)``."""
    return ", ".join(
        f"{p['label']} (seed {p['seed']}{', the best feasible fixed penalty' if p['role'] == ROLES[1] else ''})"
        for p in panels
    )


def read_index(out: Path) -> dict | None:
    """``out/gallery/gallery.json`` (`build`'s index), or None when the report has no gallery."""
    path = Path(out) / FOLDER / INDEX
    return json.loads(path.read_text()) if path.exists() else None


def section(out: Path) -> list[str]:
    """The lines of REPORT.md's Gallery section from ``out/gallery/gallery.json`` (empty when there is none)."""
    index = read_index(out)
    if index is None:
        return []
    lines = ["## Gallery", ""]
    lines += [
        "One evaluation episode (the evaluation's first seed) of the median seed of each method, side by side; each "
        "frame shows the step, the running return and cost, and the run's final λ.",
        "",
    ]
    for gif in index["gifs"]:
        shown = panels_text(gif["panels"])
        notes = "".join(f" {note[0].upper()}{note[1:]}." for note in gif.get("notes", []))
        lines += [f"{gif['task']} at α = {gif['limit']:g}: {shown}.{notes}", ""]
        lines += [f"![{gif['task']}]({FOLDER}/{gif['file']})", ""]
    if index["skipped"]:
        lines += [f"Not shown ({len(index['skipped'])}): " + "; ".join(index["skipped"]) + ".", ""]
    return lines
