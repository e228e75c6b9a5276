"""dm_env's own conformance checks, for every composer environment."""

import unittest

from dm_env import test_utils
import numpy as np

from dexdlo_suite import suite

# A 0.3 s composer time limit (30 control steps) so the action sequence
# reaches LAST and the mixin checks the episode boundary too.
_TIME_LIMIT = 0.3


def _make_case(task_name):

  class Case(test_utils.EnvironmentTestMixin, unittest.TestCase):

    def make_object_under_test(self):
      return suite.load('dexdlo', task_name, environment_kwargs={
          'random_state': 0, 'time_limit': _TIME_LIMIT})

    def make_action_sequence(self):
      spec = self.environment.action_spec()
      rng = np.random.default_rng(0)
      for _ in range(40):
        yield rng.uniform(spec.minimum, spec.maximum)

  Case.__name__ = Case.__qualname__ = f'DmEnvConformance_{task_name}'
  return Case


for _name in suite.TASK_NAMES:
  globals()[f'DmEnvConformance_{_name}'] = _make_case(_name)
del _name
