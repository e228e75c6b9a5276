# Two entry points (README): `make demo` (set up, train briefly, evaluate,
# render) and `make test` (set up, run the tests). Both create .venv.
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

.PHONY: setup test test-long demo benchmark clean

$(VENV)/.installed: setup.py dexdlo_suite/_contact.c
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install -q --upgrade pip
	# CPU torch first: a later unpinned resolution would pull CUDA.
	$(PY) -m pip install -q torch==2.13.0
	$(PY) -m pip install -q -e '.[train,render,test]'
	touch $@

setup: $(VENV)/.installed

test: setup
	$(PY) -m pytest -q tests

test-long: setup
	$(PY) -m pytest -q -m long tests

# A short run with the paper's PPO settings (1e6 steps is --total_steps's
# default); --resume makes a second `make demo` reuse the finished run.
demo: setup
	$(PY) -m agents.train --task=$(TASK) --total_steps=20000 --eval_episodes=2 --logdir=$(DEMO_DIR) --resume
	$(PY) -m agents.evaluate --checkpoint=$(DEMO_DIR) --episodes=5 --output=$(DEMO_DIR)/eval.json --video=$(DEMO_DIR)/eval.mp4
	@echo "Training curves: $(DEMO_DIR)/curves.png  Video: $(DEMO_DIR)/eval.mp4  Table: $(DEMO_DIR)/eval.json"

benchmark: setup
	$(PY) -m agents.benchmark

clean:
	rm -rf $(VENV) runs
