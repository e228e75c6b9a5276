"""The in-place model update (`dexdlo_suite.reshape`) against recompiling."""

import copy
import os

from dm_control import mjcf
import mujoco
import numpy as np
import pytest

from dexdlo_suite import randomization
from dexdlo_suite import rendering
from dexdlo_suite import reshape
from dexdlo_suite import suite

_GL_WORKS, _GL_WHY = rendering.probe_backend(os.environ.get('MUJOCO_GL', 'egl'))

_RANGES = randomization.PAPER_RANGES
# (length, radius, mass): the extremes of the paper's ranges and a middle.
_DIMENSIONS = (
    (_RANGES.length.low, _RANGES.radius.high, _RANGES.mass.low),
    (_RANGES.length.high, _RANGES.radius.low, _RANGES.mass.high),
    (_RANGES.length.low, _RANGES.radius.low, _RANGES.mass.high),
    (1.4712345, 0.0213579, 0.2601234),
)


def _fresh_model(env):
  return mjcf.Physics.from_mjcf_model(env.task.root_entity.mjcf_model).model.ptr


@pytest.mark.parametrize('capsules', ['tip_to_tip', 'overlapping'])
@pytest.mark.parametrize('task_name', suite.TASK_NAMES)
def test_in_place_model_equals_a_fresh_compile(task_name, capsules,
                                               monkeypatch):
  parses = []
  from_string = mujoco.MjSpec.from_string
  monkeypatch.setattr(mujoco.MjSpec, 'from_string',
                      lambda *a, **k: parses.append(1) or from_string(*a, **k))
  env = suite.load('dexdlo', task_name, task_kwargs=dict(
      config_overrides=dict(dlo_capsules=capsules)),
                   environment_kwargs={'random_state': 0})
  task = env.task
  physics = mjcf.Physics.from_mjcf_model(task.root_entity.mjcf_model)
  model = physics.model.ptr
  reshaper = reshape.Reshaper(physics, task.dlo, task.root_entity.mjcf_model)
  for dimensions in _DIMENSIONS:
    # Run-time changes, which a recompile also undoes.
    model.body_pos[1:] += 0.01
    model.geom_friction[:, 0] *= 1.1
    model.opt.timestep *= 2
    task.dlo.set_dimensions(*dimensions)
    fresh = _fresh_model(env)
    assert reshape.model_differences(model, fresh)  # The test can fail.
    assert reshaper.update()
    assert reshape.model_differences(model, fresh) == []
    assert physics.model.ptr is model
  # The XML was parsed for the first update only; the later ones updated
  # the kept spec.
  assert len(parses) == 1


def test_model_differences_names_each_kind_of_field():
  env = suite.load('dexdlo', 'bend', environment_kwargs={'random_state': 0})
  model = env.physics.model.ptr
  other = copy.copy(model)
  assert reshape.model_differences(model, other) == []
  other.geom_size[3, 1] = np.nextafter(other.geom_size[3, 1], 1)
  other.stat.meaninertia *= 1.0 + 1e-15
  other.opt.gravity[2] = -9.0
  other.vis.map.znear = 0.5
  assert reshape.model_differences(model, other) == [
      'geom_size', 'opt.gravity', 'vis.map.znear', 'stat.meaninertia']


_STATISTICS_XML = """
<mujoco>
  <asset><hfield name="h" nrow="3" ncol="3" size="0.4 0.7 0.2 0.1"/></asset>
  <worldbody>
    <geom type="plane" size="0 0 1"/>
    <geom type="plane" size="2 5 1" pos="0 0 -1"/>
    <geom type="hfield" hfield="h" pos="3 0 0"/>
    <body pos="0.3 0.1 0.5">
      <freejoint/>
      <geom type="box" size="0.1 0.2 0.3" pos="0.05 0 0"/>
      <site pos="0 0 1.7"/>
      <body pos="0.4 0 0" quat="0.9 0.1 0.3 0">
        <joint type="hinge" pos="0.1 0 0" axis="0 1 0"/>
        <joint type="slide" axis="1 0 0"/>
        <geom type="capsule" fromto="0 0 0 0.5 0.2 0.1" size="0.03"/>
      </body>
      <body pos="-0.2 0.1 0"><joint type="ball"/><geom size="0.07"/></body>
    </body>
  </worldbody>
</mujoco>
"""


def test_statistics_are_the_compilers():
  model = mujoco.MjModel.from_xml_string(_STATISTICS_XML)
  data = mujoco.MjData(model)
  data.qpos[:] = model.qpos0
  mujoco.mj_fwdPosition(model, data)
  computed = copy.copy(model)
  computed.stat.extent = computed.stat.meansize = computed.stat.meanmass = 0
  computed.stat.meaninertia = 0
  computed.stat.center[:] = 0
  reshape._set_statistics(computed, data)  # pylint: disable=protected-access
  assert reshape.model_differences(computed, model) == []


def _run(task_name, recompile, resets=4, steps=35):
  """Observations, rewards, discounts and qpos of `resets` episodes of
  random actions, the DLO dimensions and the physics of each episode."""
  env = suite.load(
      'dexdlo', task_name, task_kwargs={'initial_successes': 1000},
      environment_kwargs={'random_state': 7,
                          'recompile_mjcf_every_episode': recompile})
  spec = env.action_spec()
  actions = np.random.RandomState(1)
  record, dimensions, physics = [], [], []
  for _ in range(resets):
    timestep = env.reset()
    dimensions.append((env.task.dlo.length, env.task.dlo.radius,
                       env.task.dlo.mass))
    physics.append(env.physics)
    record.append((timestep.observation, env.physics.data.qpos.copy()))
    for _ in range(steps):
      timestep = env.step(actions.uniform(spec.minimum, spec.maximum))
      record.append((timestep.observation, timestep.reward,
                     timestep.discount, env.physics.data.qpos.copy()))
      if timestep.last():
        break
  return record, dimensions, physics


def _assert_same(a, b):
  if isinstance(a, dict):
    assert a.keys() == b.keys()
    for key in a:
      _assert_same(a[key], b[key])
  elif isinstance(a, tuple):
    assert len(a) == len(b)
    for x, y in zip(a, b):
      _assert_same(x, y)
  else:
    assert np.array_equal(a, b)


@pytest.mark.parametrize('task_name', ['grab_left', 'bend', 'pull'])
def test_episodes_are_those_of_recompiling(task_name):
  in_place, dimensions, in_place_physics = _run(task_name, False)
  recompiled, recompiled_dimensions, recompiled_physics = _run(task_name,
                                                               True)
  # Every episode drew a new DLO, so each reset changed the model ...
  assert len(set(dimensions)) == len(dimensions)
  assert dimensions == recompiled_dimensions
  # ... which one environment updated in place, the other recompiled.
  assert all(p is in_place_physics[0] for p in in_place_physics)
  assert len({id(p) for p in recompiled_physics}) == len(recompiled_physics)
  assert len(in_place) == len(recompiled)
  for a, b in zip(in_place, recompiled):
    _assert_same(a, b)


def test_a_changed_structure_is_refused_with_what_to_do():
  env = suite.load('dexdlo', 'bend', task_kwargs={'initial_successes': 1000},
                   environment_kwargs={'random_state': 0})
  env.reset()
  physics, task = env.physics, env.task
  before = copy.copy(physics.model.ptr)
  task.dlo.bodies[3].add('site', name='extra')
  with pytest.raises(RuntimeError, match='recompile_mjcf_every_episode'):
    env.reset()
  assert reshape.model_differences(physics.model.ptr, before) == []
  # Recompiling every episode takes the new structure.
  env = suite.load('dexdlo', 'bend', task_kwargs={'initial_successes': 1000},
                   environment_kwargs={'random_state': 0,
                                       'recompile_mjcf_every_episode': True})
  env.task.dlo.bodies[3].add('site', name='extra')
  env.reset()
  assert env.physics.model.nsite == before.nsite + 1


def test_an_update_of_another_physics_is_refused():
  env = suite.load('dexdlo', 'bend', environment_kwargs={'random_state': 0})
  task = env.task
  root = task.root_entity.mjcf_model
  physics = mjcf.Physics.from_mjcf_model(root)
  compiled = reshape.CompiledModel(physics, task.dlo, root, 'compiled')
  other = mjcf.Physics.from_mjcf_model(root)
  task.dlo.set_dimensions(1.4, 0.019, 0.26)
  before = copy.copy(other.model.ptr)
  with pytest.raises(RuntimeError, match='recompile_mjcf_every_episode'):
    compiled.update(other, 'new')
  assert reshape.model_differences(other.model.ptr, before) == []
  compiled.update(physics, 'new')  # The compiled one is updated.
  assert compiled.dimensions == 'new'
  assert reshape.model_differences(
      physics.model.ptr, _fresh_model(env)) == []


def test_a_default_spring_length_is_refused():
  env = suite.load('dexdlo', 'pull', environment_kwargs={'random_state': 0})
  root = env.task.root_entity.mjcf_model
  root.default.add('default', dclass='springy').tendon.springlength = [0.5]
  reshaper = reshape.Reshaper(env.physics, env.task.dlo, root)
  env.task.dlo.set_dimensions(1.4, 0.019, 0.26)
  assert not reshaper.update()


def test_recompiling_every_episode_always_recompiles():
  env = suite.load('dexdlo', 'grab_left',
                   environment_kwargs={'random_state': 0,
                                       'recompile_mjcf_every_episode': True})
  env.reset()
  physics = env.physics
  env.reset()
  assert env.physics is not physics


@pytest.mark.skipif(not _GL_WORKS, reason=f'no OpenGL context ({_GL_WHY})')
def test_frames_are_those_of_recompiling():
  # The rendering context keeps values of the model it was made from (shadow
  # clipping and fog scale with stat.extent): an update in place frees it.
  frames = []
  for recompile in (False, True):
    env = suite.load('dexdlo', 'bend', task_kwargs={'initial_successes': 1000},
                     environment_kwargs={'random_state': 5,
                                         'recompile_mjcf_every_episode':
                                         recompile})
    env.reset()
    env.physics.render(48, 48, camera_id='front')
    env.reset()
    frames.append(env.physics.render(48, 48, camera_id='front'))
  assert np.array_equal(frames[0], frames[1])
