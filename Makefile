# Entry points: `make demo` (small grid-world reproduction) and `make test`. Both set up .venv on first use.
SHELL := /bin/bash
.DEFAULT_GOAL := help

# PYTHONDONTWRITEBYTECODE=1 is set on this machine, so no bytecode is ever cached and every Python start recompiles
# torch (~10 s): write it, into a cache folder of the repo (ignored by git) rather than into .venv.
unexport PYTHONDONTWRITEBYTECODE
export PYTHONPYCACHEPREFIX := $(CURDIR)/.cache/pycache
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.synced
UV = $(shell command -v uv 2>/dev/null || echo python3 -m uv)
# The project runs on CPython 3.12 (EnvPool has no wheels for 3.11). PYTHON=/path/to/python3.12 overrides; otherwise
# the first 3.12 that starts among python3.12 on PATH, uv's own interpreters and pyenv's installed versions (pyenv's
# shims fail outside a directory that selects the version, so the versions folder is searched directly).
PYENV_VERSIONS := $(or $(PYENV_ROOT),$(HOME)/.pyenv)/versions
PYTHON ?= $(shell for p in python3.12 $$($(UV) python find 3.12 2>/dev/null) \
	$$(ls -d $(PYENV_VERSIONS)/3.12*/bin/python3.12 2>/dev/null | sort -rV); do \
	"$$p" -c 'import sys; sys.exit(sys.version_info[:2] != (3, 12))' 2>/dev/null && { command -v "$$p"; break; }; done)
WORKERS ?= 2
# pytest-xdist processes for make test (auto: one per core); the tests' own sweeps start their workers beside them.
TEST_WORKERS ?= auto

RCPO := $(PY) -m benchmark
PYTEST = $(PY) -m pytest -q -n $(TEST_WORKERS) --dist worksteal
CI_RUNS := .cache/compare-ci

.PHONY: help setup demo test test-fast test-cluster lint format clean compare-ci reference readme reproduce-gridworld report-gridworld reproduce-mujoco report-mujoco bench bench-baseline highway-fidelity robots-fidelity reproduce-highway report-highway reproduce-pointmaze report-pointmaze reproduce-velocity report-velocity report-settle omnisafe-env peer-omnisafe velocity-fidelity

help:
	@echo "make demo   - set up, then RCPO vs fixed penalties vs the exact optimum on the Mars rover -> results/demo/"
	@echo "make test   - set up, then lint and the test suite"
	@echo "make test-cluster - two Ray nodes on loopback: a sweep over them, a lost node, refused tokens"
	@echo "make lint   - ruff check and format check;  make format - apply ruff format"
	@echo "make reproduce-gridworld - the paper's grid-world experiment (resumable) -> results/gridworld/"
	@echo "make reproduce-mujoco [SUITE=lite|full] - the paper's robotics experiment (resumable) -> results/mujoco/"
	@echo "make reproduce-highway - RCPO on DQN on both driving tasks (resumable) -> results/highway/"
	@echo "make report-highway - rebuild results/highway/ from its committed runs (no training)"
	@echo "make reproduce-pointmaze - RCPO, PID, fixed penalties and scripted routes on PointMaze-Hazard-v0 (resumable) -> results/pointmaze/"
	@echo "make report-pointmaze - rebuild results/pointmaze/ from its committed runs (no training)"
	@echo "make report-settle - the settling study's table (has λ settled by the written rule?) -> results/highway-settle/settle.md"
	@echo "make highway-fidelity - scripted drivers on highway-env and EnvPool side by side -> results/highway/"
	@echo "make robots-fidelity  - the six v5 robots on gymnasium and EnvPool, fixed policies -> results/mujoco-envpool/"
	@echo "make compare-ci - a small grid-world sweep compared with results/reference/ (part of make test)"
	@echo "make reference  - regenerate results/reference/ (when a change is meant to alter results)"
	@echo "make readme     - rewrite the generated blocks of README.md and docs/ from the committed results"
	@echo "make bench      - RCPO training vs env-only throughput per task; highway tasks vs highway-fast-v0; ours vs OmniSafe"
	@echo "make bench-baseline BASELINE=DIR - Hopper-Torque-v2 training vs v1 on the checkout DIR (per CPU-second)"
	@echo "make peer-omnisafe [PEER_TASKS=.. PEER_SEEDS=.. PEER_STEPS=.. PEER_EPOCH=..] - OmniSafe 0.5.0 (own env) -> run folders"
	@echo "make reproduce-velocity - our RCPO, PID, PPO and OmniSafe's RCPO, PPO-Lag, CPPO-PID on the velocity tasks (resumable) -> results/velocity/"
	@echo "make report-velocity - rebuild results/velocity/ from its committed runs (no training)"
	@echo "make velocity-fidelity - fixed policies on our velocity tasks and Safety-Gymnasium's -> results/velocity-fidelity/"

# (Re)create the venv when it is missing or older than the lock; install uv with pip if absent.
$(STAMP): pyproject.toml uv.lock
	@command -v uv >/dev/null 2>&1 || python3 -m uv --version >/dev/null 2>&1 || python3 -m pip install --quiet uv || python3 -m pip install --quiet --user uv
	@py="$(PYTHON)"; if [ -z "$$py" ]; then echo "No Python 3.12 on PATH, in uv or under pyenv: asking uv to download one"; py=3.12; fi; \
	echo "$(UV) sync --frozen --extra ray --extra log --extra render --python $$py"; \
	$(UV) sync --frozen --extra ray --extra log --extra render --python "$$py" || { echo "make: could not create .venv with Python 3.12." \
	"Install CPython 3.12 (uv python install 3.12, pyenv install 3.12, or your system's python3.12 package)" \
	"or pass PYTHON=/path/to/python3.12." >&2; exit 2; }
	@touch $@

setup: $(STAMP)

# Resumable like every sweep: finished runs under results/demo/runs are reused.
demo: $(STAMP)
	$(RCPO) sweep benchmark/suites/demo.toml --workers $(WORKERS) --out results/demo/runs
	$(RCPO) report results/demo/runs --suite benchmark/suites/demo.toml --out results/demo --title "make demo: RCPO on the Mars rover"
	@cat results/demo/tables.md

test: $(STAMP) lint compare-ci
	$(PYTEST) -m "not cluster"

# The edit loop's tier: what is marked slow (learning checks) or e2e (sweeps, end-to-end runs) waits for make test.
test-fast: $(STAMP) lint
	$(PYTEST) -m "not slow and not e2e and not cluster"

# Two Ray nodes on a loopback address, a sweep over them, a lost node, refused tokens (docs/cluster.md). One process:
# the tests share the nodes, which take about a minute to start on a busy 2-core machine.
test-cluster: $(STAMP)
	$(PY) -m pytest -q -n 0 -m cluster tests/test_cluster.py

# Fresh runs every time: reusing finished runs by config hash would compare old code with the reference.
compare-ci: $(STAMP)
	rm -rf $(CI_RUNS)
	$(RCPO) sweep benchmark/suites/compare-ci.toml --workers $(WORKERS) --out $(CI_RUNS)
	$(RCPO) compare results/reference $(CI_RUNS)

reference: $(STAMP)
	rm -rf .cache/reference-runs
	$(RCPO) sweep benchmark/suites/compare-ci.toml --workers $(WORKERS) --out .cache/reference-runs
	$(RCPO) report .cache/reference-runs --suite benchmark/suites/compare-ci.toml --out results/reference \
		--title "Reference for make compare-ci"

# The reproductions' reports carry a gallery (`report --gallery`, docs/observe.md: one evaluation episode of the
# median seed of RCPO, the best feasible fixed penalty and unconstrained per table, from the committed weights).
# The robots and PointMaze render through OpenGL (EGL or OSMesa, docs/observe.md); GALLERY= leaves it out.
GALLERY ?= --gallery

# Resumable across sessions and machines like the other reproductions: the finished run folders (with their small
# weights) are committed under results/gridworld/runs and skipped; the report is rebuilt from all of them.
reproduce-gridworld: $(STAMP)
	$(RCPO) sweep benchmark/suites/gridworld.toml --workers $(WORKERS) --out results/gridworld/runs
	$(RCPO) report results/gridworld/runs --suite benchmark/suites/gridworld.toml --out results/gridworld $(GALLERY) \
		--title "Grid-world reproduction (RCPO, Section 5.1)"

# Rebuild the committed grid-world report from its committed tables (no training).
report-gridworld: $(STAMP)
	$(RCPO) report results/gridworld

# SUITE=full (the paper's scale: 1M steps, 5 seeds) -> results/mujoco/, its finished run folders committed under
# results/mujoco/runs with their final policy weights (`rcpo-bench evaluate` re-scores them), so a fresh clone resumes
# the sweep; SUITE=lite (300k steps, 3 seeds, a quick look)
# -> results/mujoco-lite/ (not committed).
SUITE ?= lite
MUJOCO_SUITE = benchmark/suites/$(if $(filter full,$(SUITE)),mujoco,mujoco-$(SUITE)).toml
MUJOCO_OUT = results/mujoco$(if $(filter full,$(SUITE)),,-$(SUITE))
reproduce-mujoco: $(STAMP)
	@test -f $(MUJOCO_SUITE) || { echo "SUITE=$(SUITE): no $(MUJOCO_SUITE); use SUITE=lite or SUITE=full"; exit 2; }
	$(RCPO) sweep $(MUJOCO_SUITE) --workers $(WORKERS) --out $(MUJOCO_OUT)/runs
	$(RCPO) report $(MUJOCO_OUT)/runs --suite $(MUJOCO_SUITE) --out $(MUJOCO_OUT) $(GALLERY) \
		--title "MuJoCo torque-constraint reproduction (RCPO, Section 5.2), suite $(SUITE)"

# Resumable across sessions and machines: the finished run folders are committed under results/highway/runs, with
# their DQN weights (model.pt: `rcpo-bench evaluate` and the gallery re-use them), so a fresh clone continues the
# sweep; the report (tables, figures, REPORT.md) goes to results/highway/.
reproduce-highway: $(STAMP)
	$(RCPO) sweep benchmark/suites/highway.toml --workers $(WORKERS) --out results/highway/runs
	$(RCPO) report results/highway/runs --suite benchmark/suites/highway.toml --out results/highway $(GALLERY) \
		--title "Highway reproduction (RCPO on DQN, EnvPool's highway-fast), seed scheme 2, 150k steps"

report-highway: $(STAMP)
	$(RCPO) report results/highway

# Resumable like reproduce-highway: the finished run folders are committed under results/pointmaze/runs with their
# PPO weights (model.pt, for `rcpo-bench evaluate` and the gallery).
reproduce-pointmaze: $(STAMP)
	$(RCPO) sweep benchmark/suites/pointmaze.toml --workers $(WORKERS) --out results/pointmaze/runs
	$(RCPO) report results/pointmaze/runs --suite benchmark/suites/pointmaze.toml --out results/pointmaze $(GALLERY) \
		--title "PointMaze with a hazard (gymnasium-robotics): RCPO, PID-Lagrangian, fixed penalties, scripted routes"

report-pointmaze: $(STAMP)
	$(RCPO) report results/pointmaze

# The settling study of the driving task (benchmark/suites/highway-settle.toml), from its committed runs.
report-settle: $(STAMP)
	$(PY) -m benchmark.report.settle results/highway-settle/runs --out results/highway-settle/settle.md

# The scripted drivers on highway-env (v0) and EnvPool (v1), 500 seeded episodes each (about 40 min on one core).
highway-fidelity: $(STAMP)
	$(PY) -m tasks.highway.bench fidelity --episodes 500 --out results/highway/fidelity.csv

# Zero, random and trained (PPO, 300k steps, seed 100; trained first when missing) policies, 200 episodes each, on
# gymnasium's and EnvPool's v5 robots (about 30 min on one core, most of it training the six policies).
robots-fidelity: $(STAMP)
	$(PY) -m benchmark.fidelity --episodes 200 --out results/mujoco-envpool/fidelity.csv

# Rebuild the committed report from its tables (no runs needed).
report-mujoco: $(STAMP)
	$(RCPO) report results/mujoco

# The README's results block and docs/statistics.md's coverage table, from committed data (no training); a second
# run changes nothing.
readme: $(STAMP)
	$(PY) -m benchmark.report.readme

lint: $(STAMP)
	$(VENV)/bin/ruff check .
	$(VENV)/bin/ruff format --check .

format: $(STAMP)
	$(VENV)/bin/ruff format .
	$(VENV)/bin/ruff check --fix .

# highway-env steps at ~40/s, so the highway-fast-v0 comparison is short (300 steps, EnvPool's tasks 20x that).
# The OmniSafe comparison needs make omnisafe-env (skipped with one line without it).
bench: $(STAMP)
	@mkdir -p results/bench
	set -o pipefail; { \
	$(PY) -m benchmark.bench Hopper-Torque-v1 --robots Hopper-v5 Walker2d-v5 HalfCheetah-v5 Swimmer-v5 Humanoid-v5 Ant-v5 && \
	$(PY) -m benchmark.bench PointMaze-Hazard-v0 --repetitions 3 && \
	$(PY) -m benchmark.bench GridWorld-MarsRover-v0 --learner dqn --repetitions 3 && \
	$(PY) -m benchmark.bench Highway-Collision-v1 Highway-Speed-v1 --repetitions 3 --highway 300 && \
	$(PY) -m benchmark.bench --omnisafe Hopper-Velocity-v1 --repetitions 3; \
	} 2>&1 | grep -v -i -e deprecat -e "^$$" -e "reward functions were updated" | tee results/bench/bench.txt

# OmniSafe 0.5.0 as a peer, in its own environment (an optional extra: nothing in demo or test needs it). It needs
# Python 3.10 (Safety-Gymnasium fails on 3.11+): PYTHON310=/path, else pyenv's newest 3.10, else python3.10 on PATH.
# Its pins do not install here; benchmark/peers/omnisafe-overrides.txt overrides them (uv's --override).
OMNISAFE_VENV := .cache/omnisafe-venv
OMNISAFE_STAMP := $(OMNISAFE_VENV)/.installed
PYTHON310 ?= $(or $(shell ls -d $(PYENV_VERSIONS)/3.10*/bin/python3.10 2>/dev/null | sort -rV | head -1),$(shell command -v python3.10 2>/dev/null))
PEER_TASKS ?= Hopper-Velocity-v1
PEER_ALGOS ?= rcpo ppo-lag cppo-pid
PEER_SEEDS ?= 0
PEER_STEPS ?= 1000000
PEER_OUT ?= runs/velocity-omnisafe
PEER_EPOCH ?=

$(OMNISAFE_STAMP): benchmark/peers/omnisafe-overrides.txt
	@test -n "$(PYTHON310)" || { echo "make peer-omnisafe: OmniSafe 0.5.0 needs Python 3.10 and none was found (pyenv install 3.10, or PYTHON310=/path/to/python3.10)" >&2; exit 2; }
	@mkdir -p .cache; echo "installing OmniSafe 0.5.0 into $(OMNISAFE_VENV) with $(PYTHON310) (log: .cache/omnisafe-install.log)"
	@{ $(UV) venv --allow-existing --python "$(PYTHON310)" $(OMNISAFE_VENV) && \
	$(UV) pip install --python $(OMNISAFE_VENV)/bin/python --override benchmark/peers/omnisafe-overrides.txt omnisafe==0.5.0; \
	} > .cache/omnisafe-install.log 2>&1 || { echo "make peer-omnisafe: OmniSafe 0.5.0 could not be installed into $(OMNISAFE_VENV) (see .cache/omnisafe-install.log)" >&2; exit 2; }
	@touch $@

omnisafe-env: $(OMNISAFE_STAMP)

# Safety-Gymnasium's velocity tasks (issue 38): our suite (benchmark/suites/velocity.toml), then OmniSafe's RCPO,
# PPO-Lag and CPPO-PID as the suite's [peers.omnisafe] declares them (same six tasks and budget, 3 seeds; OmniSafe's
# own environment), into one result set -> results/velocity/. Resumable: the finished run folders (with their
# weights) are committed under results/velocity/runs and skipped, ours by the sweep and OmniSafe's by the peer runner.
reproduce-velocity: $(STAMP) $(OMNISAFE_STAMP)
	$(RCPO) sweep benchmark/suites/velocity.toml --workers $(WORKERS) --out results/velocity/runs
	$(PY) -m benchmark.peers.omnisafe --suite benchmark/suites/velocity.toml --out results/velocity/runs
	$(RCPO) report results/velocity/runs --suite benchmark/suites/velocity.toml --out results/velocity $(GALLERY) \
		--title "Safety-Gymnasium's velocity tasks: RCPO, PID-Lagrangian and PPO beside OmniSafe's RCPO, PPO-Lag and CPPO-PID"

report-velocity: $(STAMP)
	$(RCPO) report results/velocity

# Zero and random actions, 100 seeded episodes each, on our six velocity tasks and Safety-Gymnasium's (stepped in
# OmniSafe's environment). VELOCITY_POLICIES="zero random trained" adds our unconstrained PPO (300k steps, seed 100;
# not Humanoid, whose observation layouts differ), trained first when missing.
VELOCITY_POLICIES ?= zero random
velocity-fidelity: $(STAMP) $(OMNISAFE_STAMP)
	@mkdir -p results/velocity-fidelity
	set -o pipefail; $(PY) -m benchmark.velocity_fidelity --episodes 100 --policies $(VELOCITY_POLICIES) \
		--out results/velocity-fidelity/fidelity.csv 2>&1 | grep -v -e WARNING -e "^$$" | tee results/velocity-fidelity/fidelity.txt

# Resumable: complete run folders under PEER_OUT are skipped.
peer-omnisafe: $(STAMP) $(OMNISAFE_STAMP)
	$(PY) -m benchmark.peers.omnisafe --tasks $(PEER_TASKS) --algos $(PEER_ALGOS) --seeds $(PEER_SEEDS) \
		--steps $(PEER_STEPS) $(if $(PEER_EPOCH),--steps-per-epoch $(PEER_EPOCH)) --out $(PEER_OUT)
# The v2 robots (EnvPool) against v1 on another checkout's code -> results/bench/baseline.txt; the robotics issue's
# "cheaper first" is measured against the last commit before v2 (486ca00):
# git worktree add --detach /tmp/base 486ca00 && make bench-baseline BASELINE=/tmp/base
BASELINE ?= .cache/base
bench-baseline: $(STAMP)
	@mkdir -p results/bench
	set -o pipefail; { echo "baseline: $(BASELINE) at commit $$(git -C $(BASELINE) rev-parse --short HEAD)"; \
		$(PY) -m benchmark.bench Hopper-Torque-v2 --baseline $(BASELINE) --baseline-task Hopper-Torque-v1 \
		--steps 61440 --repetitions 5 2>&1 | grep -v -i -e deprecat -e "^$$"; } | tee results/bench/baseline.txt

clean:
	rm -rf .cache runs
