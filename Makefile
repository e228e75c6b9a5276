# Two entry points (README): `make demo` (set up, evaluate a shipped policy,
# render it, train briefly) and `make test` (set up, run the tests). Both
# create .venv.
PYTHON ?= python3
VENV ?= .venv
PY := $(VENV)/bin/python
# The Menagerie model: tests and CI read it from ../shared/menagerie when that
# folder exists; elsewhere mujoco_menagerie downloads it on first use.
MENAGERIE_ROOT ?= $(shell [ -d ../shared/menagerie ] && cd ../shared/menagerie && pwd)
export MENAGERIE_ROOT
MUJOCO_GL ?= egl
export MUJOCO_GL
TASK ?= grab_right
DEMO_DIR ?= runs/demo

.PHONY: setup test test-long demo benchmark train results pull-gait clean

$(VENV)/.installed: setup.py dexdlo_suite/_contact.c
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install -q --upgrade pip
	# CPU torch first: a later unpinned resolution would pull CUDA.
	$(PY) -m pip install -q torch==2.13.0
	# sweep and tsne: Ray Tune and scikit-learn, which tests/test_sweep.py
	# and tests/test_tsne.py need (about 16 s more with a warm pip cache).
	$(PY) -m pip install -q -e '.[train,render,test,sweep,tsne]'
	touch $@

setup: $(VENV)/.installed

test: setup
	$(PY) -m pytest -q tests

test-long: setup
	$(PY) -m pytest -q -m long tests

# What the suite can do, in about 2 minutes on 2 cores after setup: a shipped
# policy evaluated at full randomization (JSON, and an MP4 of its first
# episode), then a short training run with the paper's settings. --resume
# makes a second `make demo` reuse the finished run.
DEMO_TASK ?= grab_left
DEMO_STEPS ?= 8192
demo: setup
	$(PY) -m agents.evaluate --policy=pretrained:$(DEMO_TASK) --episodes=5 --initial_successes=1000 --output=$(DEMO_DIR)/eval.json --video=$(DEMO_DIR)/eval.mp4
	$(PY) -m agents.train --task=$(DEMO_TASK) --total_steps=$(DEMO_STEPS) --eval_every=4096 --eval_episodes=1 --torch_threads=1 --update_threads=1 --logdir=$(DEMO_DIR)/train --resume
	@echo
	@echo "The short run does not succeed yet: the paper trains 1e6 steps, about 2 h on 2 cores (docs/performance.md)."
	@echo "From scratch, even 1e6 steps give 0 % on the grabs and pull here; the shipped policies were warm-started (README, Training)."
	@echo "Evaluation of pretrained:$(DEMO_TASK): $(DEMO_DIR)/eval.json  video: $(DEMO_DIR)/eval.mp4"
	@echo "Short run: $(DEMO_DIR)/train (curves.png, metrics.csv, checkpoints/)"

# The paper's training run of one task and seed (1e6 steps, evaluated every
# 1e4 on 10 episodes), resumable: run the same command again after a kill.
# CONDITION: a from_scratch condition (agents/experiments.py) on top of the
# paper's setting, e.g. vertical+joint_limit+lr3e-5_after10.
SEED ?= 0
RUNS ?= runs
CONDITION ?=
LOGDIR ?= $(RUNS)/$(TASK)/$(if $(CONDITION),$(CONDITION)/)seed_$(SEED)
train: setup
	$(PY) -m agents.train --task=$(TASK) --seed=$(SEED) $(if $(CONDITION),--condition=$(CONDITION)) --eval_every=10000 --eval_episodes=10 --checkpoint_every=20000 --logdir=$(LOGDIR) --resume

# A finished (or stopped) run's results, as committed under docs/results:
# 100 deterministic episodes at the curriculum level the run reached, 100 at
# full randomization, the curves, the metrics and the commands that made it.
RESULTS ?= docs/results/$(TASK)
# Extra agents.evaluate flags, e.g. --torch_threads=1 for evaluations run side by side.
EVAL_FLAGS ?=
results: setup
	mkdir -p $(RESULTS)
	$(PY) -m agents.evaluate --checkpoint=$(LOGDIR) --episodes=100 --output=$(RESULTS)/eval.json $(EVAL_FLAGS)
	$(PY) -m agents.evaluate --checkpoint=$(LOGDIR) --episodes=100 --initial_successes=1000 --output=$(RESULTS)/eval_full_randomization.json $(EVAL_FLAGS)
	cp $(LOGDIR)/metrics.csv $(LOGDIR)/curves.png $(LOGDIR)/invocations.jsonl $(RESULTS)/

# The shipped pull gait (assets/gaits.json): a search from the grab_right
# gait at 0.1 kg, each next weight's search starting from the last one's best.
GAIT_DIR ?= runs/gaits
pull-gait: setup
	mkdir -p $(GAIT_DIR)
	$(PY) -m agents.gait_search --task=pull --task_kwargs='{"weight_mass": 0.1}' --start=grab_right --iterations=15 --episode_steps=1000 --evaluate_episodes=0 --output=$(GAIT_DIR)/pull_0.1.json
	$(PY) -m agents.gait_search --task=pull --task_kwargs='{"weight_mass": 0.2}' --start=pull --start_gaits=$(GAIT_DIR)/pull_0.1.json --iterations=15 --episode_steps=1000 --evaluate_episodes=0 --output=$(GAIT_DIR)/pull_0.2.json
	$(PY) -m agents.gait_search --task=pull --task_kwargs='{"weight_mass": 0.3}' --start=pull --start_gaits=$(GAIT_DIR)/pull_0.2.json --iterations=15 --episode_steps=1000 --evaluate_episodes=0 --output=$(GAIT_DIR)/pull_0.3.json
	$(PY) -m agents.gait_search --task=pull --task_kwargs='{"weight_mass": 0.4}' --start=pull --start_gaits=$(GAIT_DIR)/pull_0.3.json --iterations=15 --episode_steps=1500 --output=$(GAIT_DIR)/pull_0.4.json

benchmark: setup
	$(PY) -m agents.benchmark

clean:
	rm -rf $(VENV) runs
