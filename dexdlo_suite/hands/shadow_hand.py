"""The Menagerie Shadow Hand (right) as a composer entity.

The model is not shipped with this package: it is located through
`mujoco_menagerie.get("shadow_hand").path()`, which downloads it on first use
or reads it from the folder named by the `MENAGERIE_ROOT` environment
variable (a folder that holds `shadow_hand/`).

In the Menagerie model the forearm lies along +x with the palm facing +z and
the thumb on the -y side. We keep that orientation: the hand base (the
forearm's root) is the entity's origin. For a palm-up right hand seen by its
owner, the thumb is on the right, so the hand's **right-hand side is -y** and
its left-hand side is +y (see `RIGHT_SIDE_DIRECTION`).
"""

import os

from dm_control import composer
from dm_control import mjcf
import mujoco_menagerie
import numpy as np

from dexdlo_suite.hands import base
from dexdlo_suite.hands import shadow_hand_constants as consts

# Unit vector, world frame, pointing to the hand's right-hand (thumb) side.
RIGHT_SIDE_DIRECTION = np.array([0.0, -1.0, 0.0])
# Unit vector, world frame, along the fingers (palm to fingertips).
FINGER_DIRECTION = np.array([1.0, 0.0, 0.0])


class HandModelNotFoundError(RuntimeError):
  """The Menagerie Shadow Hand model could not be located."""


def menagerie_hand_path():
  """Path of the Menagerie `right_hand.xml`, or a clear error."""
  root = os.environ.get('MENAGERIE_ROOT')
  try:
    folder = mujoco_menagerie.get(consts.MENAGERIE_ROBOT).path()
  except Exception as error:  # Download, checksum or lookup failures.
    raise HandModelNotFoundError(
        f'The Shadow Hand model could not be loaded ({error}). Set '
        'MENAGERIE_ROOT to a folder that holds shadow_hand/ (currently '
        f'MENAGERIE_ROOT={root!r}), or allow mujoco_menagerie to download '
        'it once.') from error
  path = os.path.join(str(folder), consts.MENAGERIE_XML)
  if not os.path.isfile(path):
    raise HandModelNotFoundError(
        f'{path} does not exist. Set MENAGERIE_ROOT to a folder that holds '
        f'shadow_hand/{consts.MENAGERIE_XML} (currently '
        f'MENAGERIE_ROOT={root!r}).')
  return path


class ShadowHand(base.Hand):
  """Fixed-base right Shadow Hand: 24 joints, 20 position actuators."""

  right_side_direction = RIGHT_SIDE_DIRECTION
  finger_direction = FINGER_DIRECTION

  def _build(self, name='shadow_hand'):
    self._mjcf_root = mjcf.from_path(menagerie_hand_path())
    self._mjcf_root.model = name
    # The Menagerie file sets cone="elliptic" impratio="10"; attached, these
    # would silently apply to the whole scene. The arena decides instead.
    self._mjcf_root.option.cone = None
    self._mjcf_root.option.impratio = None

    find = self._mjcf_root.find
    self._joints = tuple(find('joint', n) for n in consts.JOINT_NAMES)
    self._actuators = tuple(find('actuator', n) for n in consts.ACTUATOR_NAMES)
    self._fingertip_sites = tuple(
        find('body', body).add('site', name=site, pos=pos, size=[0.004],
                               rgba=[1, 0.2, 0.2, 1], group=4)
        for site, body, pos in consts.FINGERTIP_SITES)
    site, body, pos = consts.PALM_SITE
    self._palm_site = find('body', body).add(
        'site', name=site, pos=pos, size=[0.006], rgba=[0.2, 1, 0.2, 1],
        group=4)
    surface = {
        site: find('body', body).add('site', name=site, size=[0.003], group=5)
        for site, body in consts.SURFACE_SITES}
    surface.update(zip(consts.FINGERTIP_NAMES, self._fingertip_sites))
    self._surface_sites = surface
    self._base_body = find('body', consts.BASE_BODY)

  @property
  def mjcf_model(self):
    return self._mjcf_root

  @property
  def joints(self):
    """The 24 joints, in `JOINT_NAMES` order."""
    return self._joints

  @property
  def actuators(self):
    """The 20 actuators, in `ACTUATOR_NAMES` order."""
    return self._actuators

  @property
  def fingertip_sites(self):
    """Thumb, index, middle, ring and little fingertip sites."""
    return self._fingertip_sites

  @property
  def palm_site(self):
    return self._palm_site

  @property
  def base_body(self):
    return self._base_body

  @property
  def actuator_names(self):
    return consts.ACTUATOR_NAMES

  @property
  def thumb_chain_sites(self):
    return tuple(self._surface_sites[n] for n in consts.THUMB_CHAIN)

  @property
  def index_chain_sites(self):
    return tuple(self._surface_sites[n] for n in consts.INDEX_CHAIN)

  @property
  def wrist_site(self):
    return self._surface_sites['wrist']

  @property
  def base_site(self):
    return self._surface_sites['base']

  def surface_site(self, name):
    """A site of the contact-state surfaces, by its constants name."""
    return self._surface_sites[name]
