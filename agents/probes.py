"""What a task reading does before any training: the shares of steps in the
controlled and disabled states, how often and how early the DLO is first
controlled, and how far X moves, under fixed kinds of action (the library
part of `agents.probe`).

Action sources (`SOURCES`):
- 'random': joint targets drawn uniformly from the actuators' ranges at
  every step;
- 'mid': every target at the middle of its range (SB3's initial
  deterministic policy: its mean action is about 0, the middle of the range);
- 'gait': the task's shipped hand gait (assets/gaits.json);
- 'initial_policy': a new SB3 PPO actor of the paper's network, seeded,
  sampling its actions as it does in the first rollout;
  'initial_policy+<setting>' the same with a training setting of
  agents/experiments.py that changes the actor's noise (`NOISE_SETTINGS`:
  its initial std or its color).
"""

import dataclasses
import json
import math

import numpy as np

from dexdlo_suite import gym_env
from dexdlo_suite.tasks import observations

from . import common
from . import configs
from . import episodes
from . import experiments
from . import gaits
from . import metrics
from . import ppo
from . import vec_envs

SOURCES = ('random', 'mid', 'gait', 'initial_policy')
INITIAL_POLICY = 'initial_policy'
# The training settings that change the initial policy's draws: name ->
# agents.ppo.make_ppo's keyword arguments.
NOISE_SETTINGS = {
    name: {configs.PPO_KWARGS[field]: value for field, value in fields.items()}
    for name, fields in experiments.TRAINING_SETTINGS.items()
    if set(fields) <= {'ppo_log_std_init', 'ppo_noise_color'}}


def check_source(name):
  """The make_ppo keyword arguments of an 'initial_policy[+<setting>]'
  source, {} for the others; a UsageError for a name that is neither."""
  base, _, setting = name.partition('+')
  if base == INITIAL_POLICY and setting in NOISE_SETTINGS:
    return dict(NOISE_SETTINGS[setting])
  if name in SOURCES:
    return {}
  raise common.UsageError(
      f'--sources: unknown {name!r}; valid: {", ".join(SOURCES)}, or '
      f'{INITIAL_POLICY}+ one of {", ".join(NOISE_SETTINGS)}.')
# The readings a probe compares: the task's defaults, each reading alone
# (experiments.TASK_READINGS) and all of them.
PAPER = 'paper'
ALL_READINGS = 'readings'


def reading_names():
  """The default `--readings`: the paper's, each of TASK_READINGS alone and
  all of them together."""
  return (PAPER, *experiments.TASK_READINGS, ALL_READINGS)


def reading_overrides(name):
  """The `config_overrides` of reading `name`: 'paper' (none), 'readings'
  (every TASK_READINGS one), or names of TASK_READINGS and ACTION_CHANGES
  joined with '+', e.g. 'vertical+joint_limit+change'."""
  if name == PAPER:
    return {}
  parts = (tuple(experiments.TASK_READINGS) if name == ALL_READINGS
           else tuple(name.split('+')))
  known = experiments.TASK_OVERRIDES
  if not set(parts) <= set(known):
    raise ValueError(f'Unknown reading {name!r}; valid: {PAPER}, '
                     f'{ALL_READINGS}, or any of {", ".join(known)} joined '
                     'with +.')
  return dict(experiments.combination(*parts).task_kwargs.get(
      'config_overrides', {}))


@dataclasses.dataclass
class ProbeResult:
  reading: str
  source: str
  episodes: int
  steps: int  # control steps, all episodes.
  controlled_share: float  # of the steps.
  disabled_share: float
  capture_rate: float  # episodes with at least one controlled step.
  median_first_controlled_step: float  # over the captured episodes.
  mean_distance_moved_m: float  # toward G, first step to last.
  failures: dict  # failure reason -> episodes.


def _actor(env, seed, source, task):
  """`observation, step -> normalized action` of `source`."""
  random_state = np.random.RandomState(seed)
  size = env.action_space.shape
  if source == 'random':
    return lambda observation, step: random_state.uniform(-1.0, 1.0, size)
  if source == 'mid':
    return lambda observation, step: np.zeros(size)
  if source == 'gait':
    gaits.check_plays_on(env.dm_env.task)
    gait = gaits.check_gait(task, None)
    timestep = env.dm_env.control_timestep()
    return lambda observation, step: gaits.normalized_gait_action(
        gait, step, timestep)
  if source.partition('+')[0] == INITIAL_POLICY:
    model = ppo.make_ppo(env, seed=seed, **check_source(source))
    return lambda observation, step: model.predict(observation)[0]
  raise ValueError(f'Unknown source {source!r}; valid: {", ".join(SOURCES)}.')


def probe(task, reading, source, episode_count, max_steps, seed=0):
  """`episode_count` episodes of at most `max_steps` control steps of `source`
  on `task` with reading `reading` (no randomization: the curriculum's
  start); returns a `ProbeResult`."""
  env = vec_envs.make_env(
      task, dict(config_overrides=reading_overrides(reading)), max_steps)
  act = _actor(env, seed, source, task)
  steps = controlled = disabled = captured = 0
  first_steps, moved, failures = [], [], {}
  for episode in range(episode_count):
    observation, info = env.reset(seed=seed + episode)
    start, first = info['goal_distance'], None
    for step in range(max_steps):
      observation, _, terminated, truncated, info = env.step(
          act(observation, step))
      steps += 1
      controlled += info['controlled']
      disabled += info['disabled']
      if info['controlled'] and first is None:
        first = step
      if terminated or truncated:
        break
    if first is not None:
      captured += 1
      first_steps.append(first)
    moved.append(start - info['goal_distance'])
    if info['failure_reason']:
      failures[info['failure_reason']] = failures.get(
          info['failure_reason'], 0) + 1
  env.close()
  return ProbeResult(
      reading=reading, source=source, episodes=episode_count, steps=steps,
      controlled_share=controlled / steps, disabled_share=disabled / steps,
      capture_rate=captured / episode_count,
      median_first_controlled_step=(float(np.median(first_steps))
                                    if first_steps else math.nan),
      mean_distance_moved_m=float(np.mean(moved)), failures=failures)


SLIDE_FORCE_RATE = 10.0  # N/s: the pull on the DLO's end grows this fast.
SLIDE_DISTANCE = 0.02  # m: X has slid once it moved this far in the pull's
                       # direction relative to the palm.


def slide_force(task, reading, max_force=30.0, seed=0, hold_steps=30,
                settle_steps=50):
  """The force (N) it takes to slide the DLO through the hand's grasp.

  The task's shipped gait plays until the DLO has been controlled for
  `hold_steps` steps in a row; the hand then holds that pose (its targets
  frozen) for `settle_steps`, and a force along the DLO's sliding direction
  (toward the hand's right side for grab_left, whose X starts on the left;
  toward the left for the others) pulls on the end segment that leads,
  growing from 0 at `SLIDE_FORCE_RATE`. Returns the force when X has moved
  `SLIDE_DISTANCE` that way relative to the palm, or NaN when the gait does
  not hold the DLO, the DLO is lost first, or `max_force` is reached."""
  env = vec_envs.make_env(
      task, dict(config_overrides=reading_overrides(reading)))
  timestep = env.dm_env.control_timestep()
  gait = gaits.check_gait(task, None)
  env.reset(seed=seed)
  held = 0
  for step in range(300):
    target = gaits.normalized_gait_action(gait, step, timestep)
    *_, info = env.step(target)
    held = held + 1 if info['controlled'] else 0
    if held == hold_steps:
      break
  else:
    env.close()
    return math.nan
  for _ in range(settle_steps):
    *_, info = env.step(target)
  force = math.nan
  if info['controlled']:
    force = _ramp_until_slid(env, task, target, max_force, timestep)
  env.close()
  return force


def _ramp_until_slid(env, task, target, max_force, timestep):
  hand_task, physics = env.task, env.dm_env.physics
  direction = hand_task.hand.right_side_direction * (
      1.0 if task == 'grab_left' else -1.0)
  end = 0 if task == 'grab_left' else hand_task.dlo.num_segments - 1
  body = physics.bind(hand_task.dlo.bodies[end]).element_id
  keypoint = hand_task.config.controlled_keypoint
  relative = lambda: (hand_task.step_state.keypoints[keypoint]
                      - hand_task.step_state.palm).dot(direction)
  start, force = relative(), 0.0
  while force < max_force:
    force += SLIDE_FORCE_RATE * timestep
    physics.data.xfrc_applied[body, :3] = force * direction
    *_, terminated, truncated, _ = env.step(target)
    if terminated or truncated:
      return math.nan
    if relative() - start > SLIDE_DISTANCE:
      return force
  return math.nan


COLUMNS = tuple(field.name for field in dataclasses.fields(ProbeResult))


def run(task, readings, sources, episode_count, max_steps, seed=0,
        output=None, slide_force_output=None, log=common.print_line):
  """agents.probe: a `probe` of every reading and source, each a line and,
  with `output`, a row of that CSV (rewritten after each); with
  `slide_force_output` (a grab task), then each reading's `slide_force`,
  a line and a row of that CSV each. What cannot be run (an unknown
  reading or source, a slide force of another task) is a UsageError before
  any episode. Returns the probes' rows."""
  for reading in readings:
    try:
      reading_overrides(reading)
    except ValueError as error:
      raise common.UsageError(f'--readings: {error}') from None
  for name in sources:
    check_source(name)
  if slide_force_output and not task.startswith('grab'):
    raise common.UsageError('--slide_force_output needs a grab task, got '
                            f'--task={task}.')
  rows = []
  for reading in readings:
    for source in sources:
      result = dataclasses.asdict(probe(task, reading, source, episode_count,
                                        max_steps, seed))
      result['failures'] = json.dumps(result['failures'])
      rows.append(result)
      log(', '.join(f'{key}={value:.3g}' if isinstance(value, float)
                    else f'{key}={value}' for key, value in result.items()))
      if output:
        metrics.write_csv(output, COLUMNS, rows)
  if slide_force_output:
    forces = []
    for reading in readings:
      force = slide_force(task, reading, seed=seed)
      log(f'reading={reading}, slide_force_n={force:.3g}')
      forces.append(dict(reading=reading, slide_force_n=force))
    metrics.write_csv(slide_force_output, ('reading', 'slide_force_n'),
                      forces)
  return rows


# The observations derived from the DLO (paper Table "Observation Space"):
# what a closed-loop policy must read to act on where the DLO is.
DLO_OBSERVATIONS = ('dlo_keypoint_positions', 'dlo_to_palm_vectors',
                    'dlo_to_palm_distances', 'dlo_to_fingertip_distances',
                    'keypoint_to_goal_distance', 'keypoint_to_goal_vector')


def dlo_observation_mask(env):
  """Which elements of a `DexDLOEnv`'s stacked observation are derived from
  the DLO (`DLO_OBSERVATIONS`), as a boolean array."""
  task = env.task
  spec = env.dm_env.observation_spec()
  frame = np.concatenate([
      np.full(int(np.prod(spec[observations.observation_key(task, name)]
                          .shape)), name in DLO_OBSERVATIONS)
      for name in observations.enabled_names(task.observation_ablations)])
  return np.tile(frame, gym_env.FRAME_STACK)


def closed_loop(policy_name, episode_count, initial_successes=1000, seed=0):
  """Success rates of a policy (`episodes.load_policy`'s names) over
  `episode_count` episodes at `initial_successes`, as it is and with its
  DLO-derived observations frozen at their values of the episode's first
  observation. An open-loop policy (one that ignores where the DLO is)
  succeeds about as often either way. Returns (as_is, frozen)."""
  policy = episodes.load_policy(policy_name)
  rates = []
  for freeze in (False, True):
    env, *_ = episodes.policy_env(policy, initial_successes)
    mask = dlo_observation_mask(env)
    first = {}

    def predict(observation, freeze=freeze, mask=mask, first=first):
      if not freeze:
        return policy.predict(observation)
      if first.get('episode') is None:
        first['episode'] = observation[mask].copy()
      observation = observation.copy()
      observation[mask] = first['episode']
      return policy.predict(observation)

    results = episodes.run_episodes(
        env, predict, episode_count, seed=seed,
        on_episode=lambda result, first=first: first.update(episode=None))
    rates.append(float(np.mean([r['success'] for r in results])))
    env.close()
  return tuple(rates)


CLOSED_LOOP_COLUMNS = ('policy', 'episodes', 'success_rate',
                       'frozen_dlo_success_rate')


def run_closed_loop(name, episode_count, seed, output, log=common.print_line):
  """agents.probe --closed_loop_output: `closed_loop` of the policy `name`
  (`episodes.load_policy`'s names) at full randomization, a line and a
  one-row CSV."""
  as_is, frozen = closed_loop(name, episode_count, seed=seed)
  log(f'{name}: success {as_is:.2f} as it is, {frozen:.2f} with the DLO '
      'observations frozen')
  metrics.write_csv(output, CLOSED_LOOP_COLUMNS,
                    [dict(policy=name, episodes=episode_count,
                          success_rate=as_is, frozen_dlo_success_rate=frozen)])
  return as_is, frozen
