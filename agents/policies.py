"""Shipped policies: the actor of a trained PPO run, run without torch (the
library part of `agents.pretrained`).

`export` (`python -m agents.pretrained --checkpoint=runs/grab_right/seed_0
--eval_json=docs/results/grab_right/eval.json`) writes
`assets/policies/grab_right.npz` (the actor's weights, float16: the
paper's 1024-512-128 ReLU MLP and its 20 action means, about 4 MB) and
`assets/policies/grab_right.json` (the task, its kwargs, the training step,
the curriculum level reached, the success rate the evaluation recorded, and
where the run came from). `agents.evaluate --policy=pretrained:grab_right`
and `agents.render --policy=pretrained:grab_right` run it: the policy's
deterministic action (the Gaussian's mean, clipped to [-1, 1], as SB3's
`predict(deterministic=True)`), computed with NumPy in float32.
"""

import json
import os

import numpy as np

from . import checkpoints
from . import common
from . import normalization

PREFIX = 'pretrained:'
_LAYERS = ('mlp_extractor.policy_net.0', 'mlp_extractor.policy_net.2',
           'mlp_extractor.policy_net.4', 'action_net')


def policy_dir():
  """Where the shipped policies are (`common.asset_path`)."""
  return common.asset_path('policies')


def shipped_tasks(directory=None):
  """The tasks that have a shipped policy, sorted."""
  directory = directory or policy_dir()
  if not os.path.isdir(directory):
    return ()
  return tuple(sorted(name[:-len('.json')] for name in os.listdir(directory)
                      if name.endswith('.json')))


class UnknownPolicyError(ValueError):
  """A `pretrained:<task>` that names no shipped policy."""


class PretrainedPolicy:
  """Maps a stacked observation (the Gymnasium adapter's) to the actor's
  deterministic action in [-1, 1]."""

  def __init__(self, weights, metadata):
    # The observation normalization of the run (agents.normalization),
    # when it had one.
    self._normalize = normalization.normalizer(
        dict(obs_mean=np.asarray(weights['obs_mean'], np.float64),
             obs_var=np.asarray(weights['obs_var'], np.float64))
        if 'obs_mean' in weights else None)
    self._layers = [(np.asarray(weights[f'{name}.weight'], np.float32),
                     np.asarray(weights[f'{name}.bias'], np.float32))
                    for name in _LAYERS]
    self.metadata = dict(metadata)

  @property
  def task(self):
    return self.metadata['task']

  def __call__(self, observation):
    hidden = np.asarray(self._normalize(observation), np.float32)
    for weight, bias in self._layers[:-1]:
      hidden = np.maximum(hidden @ weight.T + bias, 0.0)
    weight, bias = self._layers[-1]
    return np.clip(hidden @ weight.T + bias, -1.0, 1.0)


def load(name, directory=None):
  """The shipped policy `name` (a task name, or `pretrained:<task>`)."""
  directory = directory or policy_dir()
  task = name[len(PREFIX):] if name.startswith(PREFIX) else name
  available = shipped_tasks(directory)
  if task not in available:
    raise UnknownPolicyError(
        f'No shipped policy for {task!r}; shipped: '
        f'{", ".join(PREFIX + t for t in available) or "none"}.')
  with open(os.path.join(directory, f'{task}.json')) as file:
    metadata = json.load(file)
  with np.load(os.path.join(directory, f'{task}.npz')) as weights:
    return PretrainedPolicy(dict(weights), metadata)


def export(checkpoint, directory, eval_json=None, source=None):
  """Writes `<task>.npz` and `<task>.json` for a training checkpoint (a zip
  or a log directory); returns the task. `eval_json`: an `agents.evaluate`
  output whose first result's success rate is recorded; `source`: free text
  (the command and commit the run came from)."""
  path = checkpoints.resolve_checkpoint(checkpoint)
  state = checkpoints.load_training_state(path)
  config = state['config']
  model = checkpoints.load_ppo(path, device='cpu')
  parameters = model.policy.state_dict()
  weights = {f'{name}.{kind}': parameters[f'{name}.{kind}'].numpy().astype(
      np.float16) for name in _LAYERS for kind in ('weight', 'bias')}
  if state.get('normalization') is not None:
    weights.update(obs_mean=state['normalization']['obs_mean'],
                   obs_var=state['normalization']['obs_var'])
  curricula = state['rng'].get('curricula') or [None]
  metadata = dict(
      task=config.task, task_kwargs=config.task_kwargs,
      max_episode_steps=config.max_episode_steps, step=state['step'],
      curriculum_state=curricula[0], source=source)
  if eval_json:
    with open(eval_json) as file:
      try:
        result = json.load(file)['results'][0]
      except (ValueError, KeyError, IndexError, TypeError) as error:
        raise common.UsageError(
            f'--eval_json {eval_json!r} is not an agents.evaluate output '
            f'({type(error).__name__}: {error}).') from error
    metadata.update(success_rate=result['success_rate'],
                    eval_episodes=result['episodes'],
                    eval_initial_successes=result['initial_successes'])
  os.makedirs(directory, exist_ok=True)
  task = config.task
  np.savez_compressed(os.path.join(directory, f'{task}.npz'), **weights)
  with open(os.path.join(directory, f'{task}.json'), 'w') as file:
    json.dump(metadata, file, indent=2)
  return task
