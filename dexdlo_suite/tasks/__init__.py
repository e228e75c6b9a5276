"""The five DexDLO tasks, registered by name.

Each factory takes the task keyword arguments and returns a composer Task;
`dexdlo_suite.suite.load` wraps it in a `composer.Environment`.
"""

from dm_control.utils import containers

from dexdlo_suite.tasks import bend as _bend
from dexdlo_suite.tasks import end_tip_control as _end_tip_control
from dexdlo_suite.tasks import grab as _grab
from dexdlo_suite.tasks import pull as _pull

REGISTRY = containers.TaggedTasks()


@REGISTRY.add('grab')
def grab_right(**kwargs):
  return _grab.Grab(_grab.grab_config(_grab.RIGHT_KEYPOINT), **kwargs)


@REGISTRY.add('grab')
def grab_left(**kwargs):
  return _grab.Grab(_grab.grab_config(_grab.LEFT_KEYPOINT), **kwargs)


@REGISTRY.add('pull')
def pull(**kwargs):
  return _pull.Pull(_pull.pull_config(), **kwargs)


@REGISTRY.add('anchored')
def end_tip_control(**kwargs):
  return _end_tip_control.EndTipControl(
      _end_tip_control.end_tip_control_config(), **kwargs)


@REGISTRY.add('anchored')
def bend(**kwargs):
  return _bend.Bend(_bend.bend_config(), **kwargs)
