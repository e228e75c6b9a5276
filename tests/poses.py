"""Hand motions that the tests play: fixed poses and periodic gaits.

A pose is joint targets (rad) by actuator; `target` turns one into an action
(every actuator not named at 0, all clipped into the actuators' ranges). A
gait is a periodic target per actuator (`agents.gaits`).
"""

import numpy as np

from agents import gaits
from dexdlo_suite.hands import shadow_hand_constants as hand_consts

# A hook: the four fingers flexed at the knuckle and curled (J3 and the
# coupled distal pair J0), the thumb open. A DLO dropped onto the upper palm
# comes to rest in the curled fingers.
HOOK = {name: 1.2 for name in hand_consts.ACTUATOR_NAMES
        if name[-2:] in ('J3', 'J0') and 'TH' not in name}


def target(env, joint_targets):
  """The action that holds `joint_targets` on a suite environment."""
  spec = env.action_spec()
  action = np.zeros(hand_consts.NUM_ACTUATORS)
  for name, value in joint_targets.items():
    action[hand_consts.ACTUATOR_NAMES.index(name)] = value
  return np.clip(action, spec.minimum, spec.maximum)


def load_gaits():
  """Open-loop periodic hand gaits by task, the shipped `assets/gaits.json`
  (`python -m agents.gait_search --task=<task> --output=assets/gaits.json`
  finds them): play one with `agents.gaits.gait_action`."""
  return gaits.load()

