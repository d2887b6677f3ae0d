"""Every committed report regenerates byte for byte from its committed tables (`rcpo-bench report DIR`)."""

import shutil
from pathlib import Path

import pytest

from benchmark.report import write_report

RESULTS = Path(__file__).resolve().parent.parent / "results"
COMMITTED = sorted(p.parent for p in RESULTS.glob("*/summary.csv") if p.parent.name != "demo")


@pytest.mark.e2e
@pytest.mark.parametrize("folder", COMMITTED, ids=[p.name for p in COMMITTED])
def test_committed_report_regenerates_byte_for_byte(folder, tmp_path):
    copy = tmp_path / folder.name
    shutil.copytree(folder, copy)
    written = write_report(copy)
    for path in written:
        committed = folder / path.relative_to(copy)
        assert committed.exists(), f"{committed} is generated but not committed"
        assert path.read_bytes() == committed.read_bytes(), f"{committed} differs from its regeneration"
