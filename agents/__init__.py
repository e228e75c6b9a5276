"""Binaries (absl flags) and the libraries they run.

Each binary, `python -m agents.<binary>`, defines its flags and a `main`
that calls a library module, which defines no flags:

  train        training.py (the settings: configs.py `TrainConfig`)
  evaluate     evaluation.py
  render       renders.py
  plot         curves.py
  sweep        experiments.py, and ray_sweep.py (on Ray Tune)
  tsne         embedding.py
  benchmark    benchmarks.py
  probe        probes.py
  gait_search  gaits.py
  pretrained   policies.py

and binaries.py, which only the binaries import, holds what they share:
the training settings' flags, their start and their one-line errors.

In a checkout this folder is the package `agents` (`python -m agents.train`).
Installed, it is `dexdlo_suite_agents` (setup.py's package_dir), a name no
other project's `agents` can take, and its binaries are the console scripts
dexdlo-train, dexdlo-evaluate, dexdlo-render, dexdlo-plot, dexdlo-benchmark,
dexdlo-sweep and dexdlo-tsne (each module's `run`). The modules import one
another relatively (`from . import common`), which works under both names.
"""
