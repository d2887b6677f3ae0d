"""The README's "Add a task" example works as printed: lint-clean where it goes, registered, contract-tested, trainable.

The tests pass whether or not the user has already added the example to ``tasks/`` (then ``Toy-Pace-v0`` is
registered on import, and the README's copy is tested in its place and the user's restored after).
"""

import contextlib
import re
import subprocess
import sys
import types

import pytest

import tasks
from benchmark.config import resolve
from benchmark.runner import run
from tests import test_registry as contract
from tests.conftest import ROOT

TASK = "Toy-Pace-v0"
MODULES = ("tasks.toy", "tasks.toy.pace")


def snippets() -> list[str]:
    """The python blocks of the "Add a task" section: the task module, ``tasks/toy/__init__.py``, the import line."""
    text = (ROOT / "README.md").read_text()
    section = text[text.index("## Add a task") : text.index("\n## ", text.index("## Add a task") + 1)]
    return re.findall(r"```python\n(.*?)```", section, re.S)


@contextlib.contextmanager
def readme_task():
    """Register the README's task from its text, stashing a ``Toy-Pace-v0`` the user registered, and restore it."""
    code = snippets()[0]
    # Imported from tasks/__init__.py, the module runs while `tasks` is half-initialised: it must use tasks.registry.
    assert "from tasks import" not in code
    saved_spec = tasks.get_spec(TASK) if TASK in [s.id for s in tasks.list_tasks()] else None
    saved_modules = {name: sys.modules.get(name) for name in MODULES}
    if saved_spec is not None:
        tasks.unregister_task(TASK)
    sys.modules["tasks.toy"] = types.ModuleType("tasks.toy")
    module = sys.modules["tasks.toy.pace"] = types.ModuleType("tasks.toy.pace")
    try:
        exec(compile(code, "README.md:tasks/toy/pace.py", "exec"), module.__dict__)
        yield TASK
    finally:
        tasks.unregister_task(TASK)
        for name, previous in saved_modules.items():
            if previous is None:
                sys.modules.pop(name, None)
            else:
                sys.modules[name] = previous
        if saved_spec is not None:
            tasks.register_task(saved_spec)


def ruff(code: str, filename: str) -> subprocess.CompletedProcess:
    ruff_bin = ROOT / ".venv" / "bin" / "ruff"
    if not ruff_bin.exists():
        pytest.skip("ruff is installed in .venv by make setup")
    return subprocess.run(
        [str(ruff_bin), "check", "--stdin-filename", filename, "-"],
        input=code,
        text=True,
        capture_output=True,
        cwd=ROOT,
    )


def test_readme_snippets_are_lint_clean_where_the_readme_puts_them():
    pace, toy_init, import_line = snippets()
    init = (ROOT / "tasks" / "__init__.py").read_text()
    first_import = next(line for line in init.splitlines() if line.startswith("from tasks import "))
    if " toy" not in first_import:  # the user has not made the edit yet: make it as the README says
        init = init.replace(first_import, import_line.strip())
    for code, filename in (
        (pace, "tasks/toy/pace.py"),
        (toy_init, "tasks/toy/__init__.py"),
        (init, "tasks/__init__.py"),
    ):
        res = ruff(code, filename)
        assert res.returncode == 0, f"{filename} as the README has it:\n{res.stdout}"


def test_readme_task_passes_the_contract_and_trains(tmp_path):
    with readme_task() as task:
        assert task in [s.id for s in tasks.list_tasks()]
        for check in (
            contract.test_env_checker,
            contract.test_costs_finite_non_negative,
            contract.test_seeded_rollouts_identical,
            contract.test_gymnasium_registration_and_spec,
            contract.test_batched_view_steps_and_autoresets,
        ):
            check(task)
        cfg = resolve(task, "rcpo", {"steps": 4096, "num_envs": 4, "eval_episodes": 8, "multiplier_lr": 0.05})
        manifest = run(cfg, tmp_path, progress=None)
    assert manifest["status"] == "complete" and manifest["summary"]["eval_episodes"] == 8
    assert manifest["summary"]["final_multiplier"] > 0  # running is tempting (more reward) and costs: λ rose


def test_readme_example_is_testable_after_the_user_added_it():
    added = TASK in [s.id for s in tasks.list_tasks()]  # the user followed the README: `import tasks` registered it
    if added:
        users = tasks.get_spec(TASK)
    else:  # a stand-in, registered as `import tasks` does once the README's edit is made
        stand_in = "tasks.gridworld.mars_rover:MarsRoverEnv"
        users = tasks.TaskSpec(id=TASK, entry_point=stand_in, constraint="mean", limit=0.3, max_episode_steps=20)
        tasks.register_task(users)
    try:
        with readme_task() as task:
            assert tasks.get_spec(task) is not users  # the README's copy, from its text
        assert tasks.get_spec(TASK) is users
    finally:
        if not added:
            tasks.unregister_task(TASK)


ALGO_MODULE = "baselines.sign_step"


def algorithm_snippets() -> tuple[str, str]:
    """The "Add an algorithm" section's module and its registration line."""
    text = (ROOT / "README.md").read_text()
    start = text.index("## Add an algorithm")
    section = text[start : text.index("\n## ", start + 1)]
    module, line = re.findall(r"```python\n(.*?)```", section, re.S)
    return module, line


@contextlib.contextmanager
def readme_algorithm():
    """Register the README's algorithm from its text (module and registration line); restore the registry."""
    from baselines import registry

    code, line = algorithm_snippets()
    name, entry = re.fullmatch(r'\s*"([^"]+)": "([^"]+)",\s*', line).groups()
    saved_table, saved_module = dict(registry.ALGORITHMS), sys.modules.get(ALGO_MODULE)
    module = sys.modules[ALGO_MODULE] = types.ModuleType(ALGO_MODULE)
    try:
        exec(compile(code, "README.md:baselines/sign_step.py", "exec"), module.__dict__)
        registry.ALGORITHMS[name] = entry
        yield name
    finally:
        registry.ALGORITHMS.clear()
        registry.ALGORITHMS.update(saved_table)
        if saved_module is None:
            sys.modules.pop(ALGO_MODULE, None)
        else:
            sys.modules[ALGO_MODULE] = saved_module


def test_readme_algorithm_is_lint_clean_where_the_readme_puts_it():
    code, line = algorithm_snippets()
    res = ruff(code, "baselines/sign_step.py")
    assert res.returncode == 0, f"baselines/sign_step.py as the README has it:\n{res.stdout}"
    table = (ROOT / "baselines" / "registry.py").read_text()
    if line.strip() not in table:  # the user has not made the edit yet: make it as the README says
        table = table.replace('    "pid": "baselines.pid:PID",\n', '    "pid": "baselines.pid:PID",\n' + line)
    res = ruff(table, "baselines/registry.py")
    assert res.returncode == 0, f"baselines/registry.py with the README's line:\n{res.stdout}"


def test_readme_algorithm_passes_the_plugin_contract(tmp_path):
    from tests import test_plugins

    with readme_algorithm() as name:
        test_plugins.test_algorithm_runs_keeps_lambda_in_bounds_and_is_deterministic(name, tmp_path)
        cfg = resolve("GridWorld-MarsRover-v0", name, {"steps": 6_000, "eval_episodes": 5, "period": 5, "limit": 0.5})
        rule = __import__("benchmark.runner", fromlist=["run_multiplier"]).run_multiplier(cfg)
        step = cfg.multiplier_learning_rate
        assert rule.update(1.0) == pytest.approx(step) and rule.update(1.0) == pytest.approx(2 * step)
        assert rule.update(0.0) == pytest.approx(step), "a constant step, whatever the size of the violation"
