"""The run directory (docs/architecture.md): paths from the config, a per-run claim, atomic files, checked results.

- **Claims.** The process that executes a run holds an exclusive lock (``flock``) on the run's ``.lock`` file for
  the whole run. A second sweep or ``run`` on the same folder never executes a run another process holds, and the
  kernel drops the lock of a killed process, so a run left ``running`` by ``kill -9`` is free to redo.
- **Atomic files.** Every file of a run is written under a temporary name in its folder and renamed into place
  (`baselines.atomic.write_atomic`, `CsvLog`): a reader sees the old file or the whole new one, never half of it.
- **Checked results.** A ``complete`` manifest lists the size and SHA-256 of each file of the run (``files``), so
  `inspect_run` can tell an intact run from one whose files were deleted, truncated or edited since.
"""

from __future__ import annotations

import contextlib
import csv
import dataclasses
import errno
import fcntl
import hashlib
import json
import os
import platform
import subprocess
import sys
import uuid
from collections.abc import Iterator
from importlib import metadata
from pathlib import Path
from typing import TYPE_CHECKING, Any

from baselines.atomic import TMP_SUFFIX, write_atomic

if TYPE_CHECKING:  # only for annotations: the store is imported by light commands that never load the learners
    from benchmark.config import RunConfig

PACKAGES = ("gymnasium", "numpy", "scipy", "torch", "pandas", "matplotlib", "mujoco", "rsl-rl-lib", "tensordict")
MANIFEST = "manifest.json"
LOCK = ".lock"
LEGACY_FILES = ("metrics.csv", "eval.csv")  # what a manifest from before ``files`` was recorded must have beside it


class StoreError(ValueError):
    """An output folder that cannot be used (not a folder, not writable); the message names it."""


class DamagedRun(ValueError):
    """A run folder whose manifest or files cannot be trusted; the message names the file and what is wrong."""


class RunHeld(RuntimeError):
    """Another process holds the run's claim (it is executing the run now)."""


def run_dir(out: Path, cfg: RunConfig) -> Path:
    """``<out>/<task>/<algo-label>/<config-hash>-s<seed>/``."""
    return Path(out) / cfg.task / cfg.label / f"{cfg.config_hash}-s{cfg.seed}"


def run_identity(cfg: RunConfig) -> dict[str, Any]:
    """The manifest keys that say which run a directory holds."""
    return {
        "task": cfg.task,
        "algo": cfg.algo,
        "label": cfg.label,
        "seed": cfg.seed,
        "config": cfg.semantic(),
        "config_hash": cfg.config_hash,
    }


def check_output_folder(path: Path, what: str = "--out") -> Path:
    """Create ``path`` if needed and check that files can be written in it, before any long computation.

    Raises:
        StoreError: if ``path`` (or a parent) is a file, or the folder cannot be created or written to.
    """
    path = Path(path)
    try:
        path.mkdir(parents=True, exist_ok=True)
        probe = path / f".write-test.{uuid.uuid4().hex}"
        os.close(os.open(probe, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o644))
        probe.unlink()
    except FileExistsError:
        raise StoreError(f"{what} {path}: a file of that name exists; it must be a folder") from None
    except NotADirectoryError:
        raise StoreError(f"{what} {path}: a parent of it is a file, not a folder") from None
    except OSError as e:
        raise StoreError(f"{what} {path}: cannot write there ({e.strerror})") from None
    return path


def remove_temporary(directory: Path) -> None:
    """Delete the temporary files a killed writer left in a run folder (only while holding its claim)."""
    for path in Path(directory).glob(f".*{TMP_SUFFIX}"):
        path.unlink(missing_ok=True)


def write_json_atomic(path: Path, data: dict[str, Any]) -> None:
    """Write JSON atomically (`write_atomic`): a reader never sees half a file."""
    text = json.dumps(data, indent=2, sort_keys=False, allow_nan=True) + "\n"
    write_atomic(path, lambda f: f.write(text.encode()))


def read_manifest(directory: Path) -> dict[str, Any] | None:
    """The manifest of a run directory, or None if there is none.

    Raises:
        DamagedRun: if the manifest cannot be read or parsed, naming the file.
    """
    path = Path(directory) / MANIFEST
    try:
        manifest = json.loads(path.read_text())
    except FileNotFoundError:
        return None
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as e:
        raise DamagedRun(f"{path}: unreadable manifest ({e})") from None
    if not isinstance(manifest, dict):
        raise DamagedRun(f"{path}: unreadable manifest (not a JSON object)")
    return manifest


# Files a run folder may lack and still be complete: the trained weights, which result sets committed before
# weights were kept leave out, so that a clone resumes a sweep from those folders without redoing them. Where the
# weights are there, they are checked against the manifest's record like every other file (`check_files`).
WEIGHT_FILES = frozenset({"model.pt"})
# TensorBoard event files (`benchmark.logs`): named by TensorBoard (time, host, process), a view of metrics.csv.
EVENT_PREFIX = "events.out.tfevents."


def optional_file(name: str) -> bool:
    """Whether a complete run may lack the file ``name``: weights (`WEIGHT_FILES`) and event files (a log view)."""
    return name in WEIGHT_FILES or name.startswith(EVENT_PREFIX)


def sha256(path: Path) -> str:
    """SHA-256 of a file's bytes, in hex."""
    digest = hashlib.sha256()
    with Path(path).open("rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def file_records(directory: Path, names: list[str]) -> dict[str, dict[str, Any]]:
    """Size and SHA-256 of each named file of a run, for its ``complete`` manifest."""
    return {n: {"bytes": (Path(directory) / n).stat().st_size, "sha256": sha256(Path(directory) / n)} for n in names}


def check_files(directory: Path, manifest: dict[str, Any]) -> None:
    """Check that the files a complete manifest lists are there, with their recorded size and SHA-256.

    A manifest written before files were recorded is checked for the presence of `LEGACY_FILES` only. Weights and
    TensorBoard event files (`optional_file`) may be missing, as in run folders committed without them; if present
    they must match.

    Raises:
        DamagedRun: naming the first file that is missing, unreadable or changed.
    """
    records = manifest.get("files")
    if not isinstance(records, dict):
        records = {name: None for name in LEGACY_FILES}
    for name, record in records.items():
        check_file(directory, name, record)


def check_file(directory: Path, name: str, record: dict[str, Any] | None) -> None:
    """Check one file of a complete run against its record in the manifest (`file_records`; None: presence only).

    Raises:
        DamagedRun: if the file is missing (and not `optional_file`), unreadable, or of another size or SHA-256.
    """
    path = Path(directory) / name
    try:
        size = path.stat().st_size
        if record is not None and size != record.get("bytes"):
            raise DamagedRun(f"{path}: {size} bytes, the manifest records {record.get('bytes')}")
        if record is not None and sha256(path) != record.get("sha256"):
            raise DamagedRun(f"{path}: its SHA-256 differs from the one the manifest records (the file changed)")
    except FileNotFoundError:
        if optional_file(name):  # run folders committed without weights or logs: the results are all there
            return
        raise DamagedRun(f"{path}: missing (the manifest says the run is complete)") from None
    except OSError as e:
        raise DamagedRun(f"{path}: unreadable ({e.strerror})") from None


# What readers of a complete run take from its manifest (`run_identity` and the runner's closing fields).
COMPLETE_KEYS = (
    "task",
    "algo",
    "label",
    "seed",
    "config",
    "config_hash",
    "limit",
    "summary",
    "env_steps",
    "wall_s",
    "start_time",
    "end_time",
)


@dataclasses.dataclass(frozen=True)
class RunState:
    """What a run folder holds.

    Attributes:
        directory: the run folder.
        status: ``absent`` (no manifest), ``complete`` (and its files intact), ``running``, ``failed``, ``damaged``
            (unreadable manifest, or complete with a missing, unreadable or changed file), or ``other`` (the
            manifest is of another config hash).
        manifest: the parsed manifest (None when absent or unreadable).
        problem: the error of a failed run, or what is damaged (naming the file).
    """

    directory: Path
    status: str
    manifest: dict[str, Any] | None = None
    problem: str | None = None

    @property
    def start_time(self) -> str | None:
        """When the manifest's run started: tells one attempt at a run from the next."""
        return (self.manifest or {}).get("start_time")


def inspect_run(directory: Path, config_hash: str | None = None) -> RunState:
    """The state of a run folder (`RunState`); with ``config_hash``, a manifest of another hash is ``other``."""
    directory = Path(directory)
    try:
        manifest = read_manifest(directory)
    except DamagedRun as e:
        return RunState(directory, "damaged", None, str(e))
    if manifest is None:
        return RunState(directory, "absent")
    if config_hash is not None and manifest.get("config_hash") != config_hash:
        return RunState(directory, "other", manifest)
    status = manifest.get("status")
    if status == "complete":
        missing = [k for k in COMPLETE_KEYS if k not in manifest]
        if missing:
            keys = ", ".join(map(repr, missing))
            return RunState(directory, "damaged", manifest, f"{directory / MANIFEST}: complete, but without {keys}")
        try:
            check_files(directory, manifest)
        except DamagedRun as e:
            return RunState(directory, "damaged", manifest, str(e))
        return RunState(directory, "complete", manifest)
    if status == "failed":
        return RunState(directory, "failed", manifest, manifest.get("error") or "failed")
    if status == "running":
        return RunState(directory, "running", manifest)
    return RunState(directory, "damaged", manifest, f"{directory / MANIFEST}: unknown status {status!r}")


def scan(root: Path, hashes: set[str] | None = None) -> list[RunState]:
    """The state of every run folder under ``root`` (a folder holding a manifest), sorted by path.

    With ``hashes`` (e.g. a suite's config hashes), only runs whose folder name starts with one of them.
    """
    states = []
    for path in sorted(Path(root).rglob(MANIFEST)):
        if hashes is not None and path.parent.name.split("-s")[0] not in hashes:
            continue
        states.append(inspect_run(path.parent))
    return states


@contextlib.contextmanager
def claim(directory: Path, wait: bool = False) -> Iterator[None]:
    """Hold the exclusive claim on a run folder (an ``flock`` on its ``.lock`` file) for the ``with`` block.

    The lock file stays in place: deleting it on release would let a process that opened the old file and one that
    creates a new one both hold "the" lock. flock is per open file, so a second claim blocks even in one process.

    Args:
        directory: the run folder (created if missing).
        wait: block until the claim is free instead of raising.

    Raises:
        RunHeld: if another process holds the claim (and ``wait`` is false), naming its process id.
    """
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    fd = os.open(directory / LOCK, os.O_RDWR | os.O_CREAT, 0o666)
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | (0 if wait else fcntl.LOCK_NB))
        except OSError as e:
            if e.errno not in (errno.EWOULDBLOCK, errno.EAGAIN):
                raise
            holder = os.pread(fd, 64, 0).decode(errors="replace").strip() or "?"
            raise RunHeld(f"{directory} is being run by another process (pid {holder})") from None
        os.ftruncate(fd, 0)
        os.pwrite(fd, f"{os.getpid()}@{platform.node()}\n".encode(), 0)
        yield
    finally:
        os.close(fd)


def git_state(cwd: Path | None = None) -> dict[str, Any]:
    """The current git commit and whether the work tree has uncommitted changes (None outside a repository)."""
    cwd = cwd or Path(__file__).resolve().parent.parent
    try:
        commit = subprocess.run(["git", "rev-parse", "HEAD"], cwd=cwd, capture_output=True, text=True, check=True)
        dirty = subprocess.run(
            ["git", "status", "--porcelain", "--untracked-files=no"],
            cwd=cwd,
            capture_output=True,
            text=True,
            check=True,
        )
        return {"commit": commit.stdout.strip(), "dirty": bool(dirty.stdout.strip())}
    except (OSError, subprocess.CalledProcessError):
        return {"commit": None, "dirty": None}


def cpu_info() -> dict[str, str | None]:
    """The CPU's model name, vendor and the vector capability torch's kernels use (``AVX512``, ``AVX2``, ``DEFAULT``).

    Recorded because the same seed gives other numbers on another CPU: torch reduces with the CPU's vector width, and
    the vendor matters too, so results agree bit for bit only between runs of one `float_class`
    (`tests/test_golden.py`).
    """
    import torch

    fields = {}
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                key, _, value = line.partition(":")
                fields.setdefault(key.strip(), value.strip())
    except OSError:  # not Linux
        fields = {"model name": platform.processor() or None}
    return {
        "model": fields.get("model name"),
        "vendor": fields.get("vendor_id"),
        "torch_capability": torch.backends.cpu.get_cpu_capability(),
    }


def cpu_capability(manifest: dict[str, Any]) -> str | None:
    """The torch CPU capability a run's manifest records (`cpu_info`), or None if it predates the record."""
    return (manifest.get("cpu") or {}).get("torch_capability")


def float_class(manifest: dict[str, Any]) -> str | None:
    """The class of CPUs on which one seed gives the same floats: torch's capability, ``-AMD`` added on AMD CPUs.

    The capability alone is not enough: an AMD EPYC with AVX-512 (platform ``…-v3296-…``) does not reproduce the
    AVX-512 golden rows of the first VMs, while with ``ATEN_CPU_CAPABILITY=avx2`` it reproduces, bit for bit, the
    rows an AVX2-only AMD EPYC recorded. So more than the capability decides the floats, and the vendor is what the
    record can tell apart (``MKL_ENABLE_INSTRUCTIONS=AVX2`` leaves the AMD rows as they are). Other vendors keep the
    bare capability, as the first rows were recorded before the vendor was; a record without a vendor (older
    manifests) falls back on the model name.

    Args:
        manifest: a run's manifest, or any dict with its ``cpu`` record (`cpu_info`).

    Returns:
        e.g. ``AVX512``, ``AVX512-AMD``, ``AVX2-AMD``; None if the record has no capability.
    """
    capability = cpu_capability(manifest)
    if capability is None:
        return None
    cpu = manifest["cpu"]
    vendor = cpu.get("vendor") or ("AuthenticAMD" if "AMD" in (cpu.get("model") or "") else None)
    return f"{capability}-AMD" if vendor == "AuthenticAMD" else capability


def node_info() -> dict[str, str | None]:
    """Where a run executes: the host name and, in a Ray worker, the Ray node id (``None`` elsewhere).

    Recorded in the manifest beside the config, never in it: which machine ran a run does not change the run.
    """
    node_id = None
    ray = sys.modules.get("ray")  # imported only in a Ray worker or driver: never imported here for this
    if ray is not None and ray.is_initialized():
        node_id = ray.get_runtime_context().get_node_id()
    return {"host": platform.node(), "ray_node_id": node_id}


def environment_info() -> dict[str, Any]:
    """Package versions, python, platform and CPU (`cpu_info`), for the manifest."""
    versions = {}
    for name in PACKAGES:
        try:
            versions[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            versions[name] = None
    return {
        "packages": versions,
        "python": sys.version.split()[0],
        "platform": platform.platform(),
        "cpu": cpu_info(),
    }


class CsvLog:
    """Append rows to a CSV file, writing the header from the first row and flushing every row.

    Rows go to a temporary file beside ``path``; `close` renames it into place, so ``path`` only ever holds a
    finished log.
    """

    def __init__(self, path: Path, columns: list[str] | None = None):
        """Start the log of ``path``; ``columns`` fixes the column order."""
        self.path = Path(path)
        self.columns = columns
        self._tmp = self.path.with_name(f".{self.path.name}.{uuid.uuid4().hex[:12]}{TMP_SUFFIX}")
        self._file = self._tmp.open("x", newline="")
        self._writer: csv.DictWriter | None = None

    def write(self, row: dict[str, Any]) -> None:
        """Append one row (columns beyond the first row's are an error)."""
        if self._writer is None:
            cols = list(self.columns or row)
            cols += [k for k in row if k not in cols]
            self._writer = csv.DictWriter(self._file, fieldnames=cols)
            self._writer.writeheader()
        self._writer.writerow({k: _fmt(v) for k, v in row.items()})
        self._file.flush()

    def close(self) -> None:
        """Finish the file and move it into place (a second call does nothing)."""
        if self._file.closed:
            return
        os.fsync(self._file.fileno())
        self._file.close()
        os.replace(self._tmp, self.path)


def _fmt(value: Any) -> Any:
    # repr of a float is the shortest string that round-trips, so CSVs compare exactly across runs.
    return repr(value) if isinstance(value, float) else value
