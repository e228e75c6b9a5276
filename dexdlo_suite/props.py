"""Props of the DexDLO scenes: anchor, pulley, weight and goal marker.

Each is a fixed composer entity; where it sits is set per episode with
`set_pose`, which moves the entity's attachment frame without a recompile.
"""

from dm_control import composer
from dm_control import mjcf

# Maximum weight of the pulling task, kg (paper Sec. "DLO Pulling").
MAX_WEIGHT_MASS = 0.4


class Anchor(composer.Entity):
  """A fixed clamp: a DLO attached to it (`anchor.attach(dlo)`) with an
  `anchored_end` is pinned at the anchor's origin by the DLO's root ball
  joint. The clamp is visual only, so it never pushes the DLO."""

  def _build(self, size=0.03, name='anchor'):
    self._mjcf_root = mjcf.RootElement(model=name)
    self._mjcf_root.worldbody.add(
        'geom', name='clamp', type='box', size=[size / 2] * 3,
        contype=0, conaffinity=0, rgba=[0.3, 0.3, 0.35, 1], group=1)

  @property
  def mjcf_model(self):
    return self._mjcf_root


class Pulley(composer.Entity):
  """A fixed pulley: the string passes through `string_site` (an ideal
  frictionless pulley of zero radius; the wheel is drawn, not simulated)."""

  def _build(self, wheel_radius=0.03, name='pulley'):
    self._mjcf_root = mjcf.RootElement(model=name)
    worldbody = self._mjcf_root.worldbody
    worldbody.add('geom', name='wheel', type='cylinder',
                  size=[wheel_radius, 0.008], quat=[0.7071068, 0.7071068, 0, 0],
                  contype=0, conaffinity=0, rgba=[0.6, 0.6, 0.65, 1], group=1)
    self._string_site = worldbody.add('site', name='string', size=[0.004])

  @property
  def mjcf_model(self):
    return self._mjcf_root

  @property
  def string_site(self):
    return self._string_site


def _check_weight_mass(mass):
  if not 0 < mass <= MAX_WEIGHT_MASS:
    raise ValueError(f'weight mass must be in (0, {MAX_WEIGHT_MASS}] kg, '
                     f'got {mass!r}.')


class Weight(composer.Entity):
  """A weight that hangs on a string, guided to move vertically (a slide
  joint along z): the paper abstracts the pulley, and a guided weight cannot
  swing into the hand. Its mass is set at run time (`set_mass`), so the
  pulling curriculum needs no recompile."""

  def _build(self, mass=MAX_WEIGHT_MASS, half_size=0.03, name='weight'):
    _check_weight_mass(mass)
    self._mjcf_root = mjcf.RootElement(model=name)
    self._body = self._mjcf_root.worldbody.add('body', name='weight')
    self._slide = self._body.add('joint', name='slide', type='slide',
                                 axis=[0, 0, 1], damping=0.01)
    self._geom = self._body.add('geom', name='block', type='box',
                                size=[half_size] * 3, mass=mass,
                                rgba=[0.45, 0.45, 0.5, 1])
    self._hook = self._body.add('site', name='hook', pos=[0, 0, half_size],
                                size=[0.004])

  @property
  def mjcf_model(self):
    return self._mjcf_root

  @property
  def body(self):
    return self._body

  @property
  def slide_joint(self):
    return self._slide

  @property
  def hook_site(self):
    return self._hook

  def set_mass(self, physics, mass):
    """Sets the weight's mass (kg) for the running model."""
    _check_weight_mass(mass)
    physics.bind(self._body).mass = mass

  def mass(self, physics):
    return float(physics.bind(self._body).mass)


class GoalMarker(composer.Entity):
  """Shows the goal G: a solid dot and a translucent sphere of the success
  radius d. Sites only: it never collides and has no mass."""

  def _build(self, radius=0.05, rgba=(0.1, 0.9, 0.2, 1.0), name='goal'):
    self._mjcf_root = mjcf.RootElement(model=name)
    worldbody = self._mjcf_root.worldbody
    self._dot = worldbody.add('site', name='dot', type='sphere', size=[0.012],
                              rgba=rgba, group=0)
    self._region = worldbody.add(
        'site', name='region', type='sphere', size=[radius],
        rgba=list(rgba[:3]) + [0.15], group=0)

  @property
  def mjcf_model(self):
    return self._mjcf_root

  @property
  def dot_site(self):
    return self._dot

