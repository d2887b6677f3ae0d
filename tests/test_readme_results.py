"""The generated blocks of README.md and docs/ rebuild byte for byte from the committed data (`make readme`).

Each committed report rebuilding byte for byte from its own tables is `tests/test_results.py`; here, the blocks made
from those reports. No test reads the prose around them.
"""

import json
import shutil

import pytest

from benchmark.report import readme
from tests.conftest import ROOT


@pytest.mark.e2e
@pytest.mark.parametrize("file, name, build", readme.BLOCKS, ids=[f"{f}:{n}" for f, n, _ in readme.BLOCKS])
def test_generated_block_rebuilds_byte_for_byte(file, name, build):
    committed = (ROOT / file).read_text()
    assert readme.replace_block(committed, name, build(ROOT)) == committed, f"{file}: run make readme"


def test_replace_block_keeps_the_text_around_it_and_is_idempotent():
    text = "intro 1\n<!-- t:begin -->\n\nold\n<!-- t:end -->\noutro 2\n"
    once = readme.replace_block(text, "t", ["new", ""])
    assert once == "intro 1\n<!-- t:begin -->\n\nnew\n\n<!-- t:end -->\noutro 2\n"
    assert readme.replace_block(once, "t", ["new", ""]) == once


@pytest.mark.parametrize(
    "text",
    ["no markers\n", "<!-- t:end -->\n<!-- t:begin -->\n", "<!-- t:begin -->\n<!-- t:begin -->\n<!-- t:end -->\n"],
)
def test_replace_block_refuses_missing_or_misplaced_markers(text):
    with pytest.raises(ValueError, match="t:begin"):
        readme.replace_block(text, "t", ["x"])


def test_results_block_refuses_an_edited_summary(tmp_path):
    """A summary edited since its report (its SHA-256 no longer the one provenance.json records) is refused."""
    folder = tmp_path / "results" / "reference"
    shutil.copytree(ROOT / "results" / "reference", folder)
    assert readme.results_block(tmp_path)[0].startswith("### The reference")
    summary = folder / "summary.csv"
    summary.write_text(summary.read_text().replace("rcpo", "rcpx", 1))
    with pytest.raises(ValueError, match=r"summary\.csv"):
        readme.results_block(tmp_path)


def test_a_report_of_part_of_its_suite_is_marked_interim_in_the_readme():
    """The caption says how many of the suite's runs a report covers when a sweep is still under way, and nothing
    when it covers them all (the reference: 15 of 15)."""
    summary = readme.committed_summary(ROOT / "results" / "reference")
    domain = readme.DOMAINS[-1]
    complete = {"suite": "compare-ci", "runs": 15, "suite_runs": 15}
    assert not readme.domain_table(domain, summary, complete)[2].startswith("**Interim")
    assert not readme.domain_table(domain, summary)[2].startswith("**Interim")
    caption = readme.domain_table(domain, summary, {**complete, "runs": 9})[2]
    assert caption.startswith("**Interim: 9 of its suite's 15 runs.** [`results/reference/REPORT.md`]")


def test_results_block_cells_are_the_method_rows_of_the_summary(tmp_path):
    """The reference table by hand: one row per method, each limit's exact J_C with its mark, then its gap."""
    from benchmark.methods import MARKS, groups, method_rows
    from benchmark.report.tables import interval_text

    folder = tmp_path / "results" / "reference"
    shutil.copytree(ROOT / "results" / "reference", folder)
    lines = readme.results_block(tmp_path)
    body = [line for line in lines if line.startswith("| ") and not line.startswith("| method")]
    summary = readme.committed_summary(folder)
    rows = {limit: {r.label: r for r in method_rows(g)} for _, limit, g in groups(summary)}
    assert [line.split(" | ")[0].lstrip("| ") for line in body] == list(rows[min(rows)])
    for line in body:
        label, *cells = line.strip("| ").split(" | ")
        for (constraint, gap), limit in zip(zip(cells[::2], cells[1::2], strict=True), sorted(rows), strict=True):
            r = rows[limit][label]
            assert constraint == f"{interval_text(r.constraint)} {MARKS[r.mark]}"
            assert gap.strip("*") == interval_text(r.gap, percent=True)
            assert gap.startswith("**") == r.best


def test_a_report_with_a_gallery_shows_its_first_gif_under_its_table(tmp_path):
    """The README shows the gallery's first GIF, captioned from its index, and nothing for a report without one."""
    domain = readme.DOMAINS[-1]
    assert readme.gallery_lines(domain, tmp_path) == []
    folder = tmp_path / "results" / domain.folder / "gallery"
    folder.mkdir(parents=True)
    panels = [
        {"role": "rcpo", "label": "rcpo", "seed": 6},
        {"role": "best feasible fixed penalty", "label": "fixed-1", "seed": 5},
    ]
    gifs = [{"task": "T-v0", "limit": 0.01, "file": "T-v0-alpha0.01.gif", "panels": panels}]
    gifs.append({**gifs[0], "limit": 0.5, "file": "T-v0-alpha0.5.gif"})
    (folder / "gallery.json").write_text(json.dumps({"gifs": gifs, "skipped": []}))
    caption, _, image, _ = readme.gallery_lines(domain, tmp_path)
    assert image == "![T-v0](results/reference/gallery/T-v0-alpha0.01.gif)"
    assert "rcpo (seed 6), fixed-1 (seed 5, the best feasible fixed penalty) on T-v0 at α = 0.01" in caption
    assert "all 2)" in caption


def test_the_reference_column_is_the_published_cell_of_each_task():
    """The robots set the paper's Table 2 RCPO cell beside each task, the velocity tasks OmniSafe's published RCPO;
    a task without one gets none (hand-copied from the paper and from OmniSafe's benchmark README)."""
    assert readme.paper_rcpo("Hopper-Torque-v2") == "26 / 1138.5"
    assert readme.paper_rcpo("Highway-Collision-v1") is None
    assert readme.omnisafe_rcpo("Hopper-Velocity-v1") == "1428.58 / 11.12"
    assert readme.omnisafe_rcpo("Walker2d-Velocity-v1") == "3064.43 / 3.02"
    assert readme.omnisafe_rcpo("Hopper-Torque-v2") is None


def test_a_by_task_table_sets_its_reference_beside_each_task_and_drops_it_when_none_has_one():
    """The velocity table (our interim runs): the OmniSafe column holds the published cell; the same table under a
    domain whose reference knows no task has no such column."""
    import dataclasses

    summary = readme.committed_summary(ROOT / "results" / "velocity")
    domain = next(d for d in readme.DOMAINS if d.folder == "velocity")
    header, _, *body = [line for line in readme.domain_table(domain, summary) if line.startswith("|")]
    assert header.split(" | ")[2].startswith("OmniSafe's published RCPO")
    for line in body:
        task = line.strip("| ").split(" | ")[0]
        assert line.strip("| ").split(" | ")[2] == readme.omnisafe_rcpo(task)
    bare = dataclasses.replace(domain, reference=("x", lambda task: None))
    assert "x" not in [c.strip() for c in readme.domain_table(bare, summary)[4].split("|")]
