"""The README's "Add a task" example works as printed: registered, contract-tested, trainable."""

import re
import sys
import types

import pytest

import tasks
from benchmark.config import resolve
from benchmark.runner import run
from tests import test_registry as contract
from tests.conftest import ROOT


@pytest.fixture
def pace_task():
    text = (ROOT / "README.md").read_text()
    section = text[text.index("## Add a task") :]
    code = re.search(r"```python\n(.*?)```", section, re.S).group(1)
    # Imported from tasks/__init__.py, the module runs while `tasks` is half-initialised: it must use tasks.registry.
    assert "from tasks import" not in code
    sys.modules.setdefault("tasks.toy", types.ModuleType("tasks.toy"))
    module = types.ModuleType("tasks.toy.pace")
    sys.modules["tasks.toy.pace"] = module
    exec(compile(code, "README.md:tasks/toy/pace.py", "exec"), module.__dict__)
    yield "Toy-Pace-v0"
    tasks.unregister_task("Toy-Pace-v0")
    sys.modules.pop("tasks.toy.pace")
    sys.modules.pop("tasks.toy")


def test_readme_task_passes_the_contract_and_trains(pace_task, tmp_path):
    assert pace_task in [s.id for s in tasks.list_tasks()]
    for check in (
        contract.test_env_checker,
        contract.test_costs_finite_non_negative,
        contract.test_seeded_rollouts_identical,
        contract.test_gymnasium_registration_and_spec,
        contract.test_batched_view_steps_and_autoresets,
    ):
        check(pace_task)
    cfg = resolve(pace_task, "rcpo", {"steps": 4096, "num_envs": 4, "eval_episodes": 8, "multiplier_lr": 0.05})
    manifest = run(cfg, tmp_path, progress=None)
    assert manifest["status"] == "complete" and manifest["summary"]["eval_episodes"] == 8
    assert manifest["summary"]["final_multiplier"] > 0  # running is tempting (more reward) and costs: λ rose
