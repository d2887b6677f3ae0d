"""Shared test set-up: a bytecode cache folder for subprocesses, one torch thread, the repo root, `cli`."""

import contextlib
import io
import os
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
# PYTHONDONTWRITEBYTECODE=1 on this machine: no bytecode is cached and every CLI subprocess recompiles torch (~10 s).
# Subprocesses write it into a cache folder of the repo instead (as `make` does for the test process itself).
os.environ.pop("PYTHONDONTWRITEBYTECODE", None)
os.environ.setdefault("PYTHONPYCACHEPREFIX", str(ROOT / ".cache" / "pycache"))


@pytest.fixture(autouse=True, scope="session")
def _one_thread():
    import torch

    torch.set_num_threads(1)


def cli(*args: str) -> subprocess.CompletedProcess:
    """``rcpo-bench ARGS`` through `benchmark.cli.main` in this process, with its exit code, stdout and stderr.

    The same code as the console script, without a new interpreter: a subprocess would import torch again
    (``python -c "import torch"``: 8.3 s of CPU on the AVX2 2-core VM, beside a sweep).
    `test_cli.test_the_console_entry_point_runs_as_a_module` keeps one true ``python -m benchmark`` subprocess;
    sweeps still run their runs in spawned worker processes.
    """
    from benchmark.cli import main

    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            code = main(list(args))
        except SystemExit as e:  # argparse's usage errors exit; main returns every other code
            code = e.code if isinstance(e.code, int) else 1
    return subprocess.CompletedProcess(["rcpo-bench", *args], code, out.getvalue(), err.getvalue())
