"""Updates a compiled model in place when only an entity's dimensions changed.

The DexDLO curriculum draws a new DLO length, radius and mass in some
episodes; a full recompile of the scene (the hand's meshes included) is
several times slower than what follows. `Reshaper` brings the compiled `mjModel` to what a fresh compile
of the current MJCF gives -- every array field, `opt`, `vis` and `stat`, bit
for bit (`model_differences` is the test) -- in a few ms:

1. The entity's MJCF alone (`entity.mjcf_model.to_xml_string()`, which
   carries the scene's `<compiler>`, `<option>` and `<size>`, parsed once
   into an `MjSpec` that later updates set values on) is compiled: a small
   model whose bodies, joints, geoms and sites are the entity's, by name, in
   the full model.
2. A pristine copy of the full model, taken right after its compile
   (`Reshaper.__init__`), receives the fields that depend on the entity's
   shape and mass (`_COPIED`, and the bodies' bounding volumes `bvh_aabb`),
   element by element, from the standalone model.
3. `mujoco.mj_setConst` recomputes what depends on qpos0: body_subtreemass,
   body_invweight0, body_margin, dof_invweight0, dof_M0, dof_length,
   tendon_length0, tendon_invweight0, actuator_length0, actuator_acc0,
   cam/light pos0, mat0/dir0 and poscom0. In MuJoCo 4.0 it does not set
   `stat` (center, extent, meansize, meanmass, meaninertia) nor the spring
   lengths of tendons without `springlength` (the length at qpos_spring):
   `_set_statistics` and `Reshaper.update` do what the compiler does.
4. The pristine copy is copied into the running model (`copy_model`), which
   so also loses every change made at run time (poses of fixed bodies,
   masses, ranges, options), as with a recompile.

`restart` then gives the physics what a new one of the updated model has.
`CompiledModel` does both when the dimensions differ from the compiled ones:
the DLO tasks call it in their episode initialisation when composer did not
compile before the episode.

The entity's elements must be the compiled ones (the same PyMJCF elements,
named, and as many in the standalone model, with the same bounding-volume
counts and `body_simple` flags), and the scene without flexes or a default
tendon `springlength`; `update` returns False, the
model untouched, when they are not, and the caller recompiles. What changed
in the MJCF outside the entity's shape and mass is not seen: the caller asks
only when the dimensions changed.
"""

import copy

import mujoco
import numpy as np

# Per-element fields that a body's, joint's, geom's or site's shape, position
# or mass decides: copied from the standalone compile.
_COPIED = {
    'body': ('body_pos', 'body_quat', 'body_ipos', 'body_iquat', 'body_mass',
             'body_inertia', 'body_sameframe'),
    'joint': ('jnt_pos', 'jnt_axis'),
    'geom': ('geom_size', 'geom_pos', 'geom_quat', 'geom_rbound', 'geom_aabb',
             'geom_sameframe'),
    'site': ('site_pos', 'site_quat', 'site_size', 'site_sameframe'),
}
_OBJECT_TYPES = {
    'body': mujoco.mjtObj.mjOBJ_BODY,
    'joint': mujoco.mjtObj.mjOBJ_JOINT,
    'geom': mujoco.mjtObj.mjOBJ_GEOM,
    'site': mujoco.mjtObj.mjOBJ_SITE,
}
_STRUCTS = ('opt', 'vis', 'stat')
# The attributes of the entity's elements that the kept standalone spec is
# updated from (`Reshaper._compile_standalone`): every one that decides a
# field of `_COPIED`. A value unset on the element is its default class's.
_SPEC_ATTRIBUTES = {
    'body': ('pos', 'quat'),
    'joint': ('pos', 'axis'),
    'geom': ('size', 'fromto', 'pos', 'quat', 'mass'),
    'site': ('pos', 'quat', 'size'),
}


def array_fields(model):
  """Names of the numpy-array attributes of an `mujoco.MjModel`."""
  return tuple(name for name in dir(model) if not name.startswith('_')
               and isinstance(getattr(model, name), np.ndarray))


def _struct_items(struct, prefix):
  """(dotted name, owner, attribute name, value) of every data attribute of
  an MjModel struct, its nested structs (vis.global_, ...) flattened, in a
  fixed order."""
  for name in dir(struct):
    if name.startswith('_'):
      continue
    value = getattr(struct, name)
    if callable(value):
      continue
    if isinstance(value, (np.ndarray, int, float)):
      yield f'{prefix}.{name}', struct, name, value
    else:
      yield from _struct_items(value, f'{prefix}.{name}')


def model_differences(a, b):
  """Names of the fields in which two MjModels differ: array fields (shape,
  dtype or bytes: NaNs with the same bits are equal), the sizes, the
  signature, the names and text buffers (bytes), and every field of `opt`,
  `vis` and `stat`. Empty when the two are the same, bit for bit."""
  differences = []
  names_a, names_b = array_fields(a), array_fields(b)
  if names_a != names_b:
    return ['array fields']
  for name in names_a:
    x, y = getattr(a, name), getattr(b, name)
    if (x.shape != y.shape or x.dtype != y.dtype
        or x.tobytes() != y.tobytes()):
      differences.append(name)
  plain = [name for name in dir(a) if not name.startswith('_')
           and isinstance(getattr(a, name), (int, bytes))]
  differences += [name for name in plain
                  if getattr(a, name) != getattr(b, name)]
  for struct in _STRUCTS:
    items_b = {name: value for name, _, _, value
               in _struct_items(getattr(b, struct), struct)}
    for name, _, _, x in _struct_items(getattr(a, struct), struct):
      if np.asarray(x).tobytes() != np.asarray(items_b[name]).tobytes():
        differences.append(name)
  return differences


def _copy_struct(destination, source):
  """Copies every data attribute of an MjModel struct into the same struct
  of another model (arrays in place)."""
  for (_, owner, name, to), (_, _, _, value) in zip(
      _struct_items(destination, ''), _struct_items(source, '')):
    if isinstance(value, np.ndarray):
      to[...] = value
    else:
      setattr(owner, name, value)


def copy_model(destination, source):
  """Copies every array field and `opt`, `vis`, `stat` of `source` into
  `destination` (same structure), in place: views of `destination`'s arrays
  stay valid."""
  for name in array_fields(source):
    np.copyto(getattr(destination, name), getattr(source, name))
  for struct in _STRUCTS:
    _copy_struct(getattr(destination, struct), getattr(source, struct))


def _update_box(low, high, points, radius):
  np.minimum(low, (points - radius[:, None]).min(axis=0, initial=np.inf),
             out=low)
  np.maximum(high, (points + radius[:, None]).max(axis=0, initial=-np.inf),
             out=high)


def _distances(a, b):
  """mju_dist3 row by row: sqrt of the squares summed x, y, z in order."""
  d = a - b
  return np.sqrt(d[:, 0] * d[:, 0] + d[:, 1] * d[:, 1] + d[:, 2] * d[:, 2])


def _sequential_sum(values):
  """The sum in order, one addition at a time, as a C loop adds (np.sum
  adds pairwise, Python's sum compensates)."""
  return float(np.cumsum(values)[-1]) if len(values) else 0.0


def _set_statistics(model, data):
  """Sets `model.stat` as MuJoCo's compiler does (setStat), from `data`
  computed at qpos0 (kinematics and the mass matrix).

  tests/test_reshape.py checks it against the compiler on the scenes and on
  a model with infinite and finite planes, a height field and every joint
  type; flexes are not handled."""
  stat = model.stat
  low, high = np.full(3, 1e10), np.full(3, -1e10)
  for points in (data.xpos[1:], data.xipos[1:], data.xanchor, data.site_xpos):
    _update_box(low, high, points, np.zeros(len(points)))
  rbound = np.array(model.geom_rbound)
  plane = (rbound <= 0) & (model.geom_type == mujoco.mjtGeom.mjGEOM_PLANE)
  sizes = model.geom_size[:, :2]
  finite = (sizes[:, 0] != 0) | (sizes[:, 1] != 0)
  # MuJoCo 4 gives an infinite plane 0.01 (measured; older versions 1).
  rbound[plane] = np.where(finite, sizes.max(axis=1) * 0.1, 0.01)[plane]
  field = (rbound <= 0) & (model.geom_type == mujoco.mjtGeom.mjGEOM_HFIELD)
  if field.any():
    rbound[field] = model.hfield_size[model.geom_dataid[field]].max(
        axis=1) * 0.1
  rbound[rbound < 0] = 0.0
  _update_box(low, high, data.geom_xpos, rbound)
  stat.center[:] = (low + high) * 0.5
  if high[0] > low[0]:
    stat.extent = max(1e-5, max(high[0] - low[0],
                                max(high[1] - low[1], high[2] - low[2])))
  # Body sizes: largest com-joint distance of the body's and its children's
  # joints, then geom rbound + com-geom distance.
  body = np.zeros(model.nbody)
  joint_body = model.jnt_bodyid
  for bodies in (joint_body, model.body_parentid[joint_body]):
    np.maximum.at(body, bodies,
                  _distances(data.xipos[bodies], data.xanchor))
  body[0] = 0.0
  geoms = np.flatnonzero(model.geom_rbound > 0)
  geom_body = model.geom_bodyid[geoms]
  keep = geom_body > 0
  geoms, geom_body = geoms[keep], geom_body[keep]
  np.maximum.at(body, geom_body, model.geom_rbound[geoms] + _distances(
      data.xipos[geom_body], data.geom_xpos[geoms]))
  if model.nflex:
    raise ValueError('Model statistics with flexes are not implemented.')
  if model.nbody > 1:
    stat.meansize = _sequential_sum(
        np.maximum(body[1:], 1e-5) / (model.nbody - 1))
  stat.extent = max(stat.extent, 2 * stat.meansize)
  if model.nbody > 1:
    stat.meanmass = _sequential_sum(model.body_mass[1:]) / (model.nbody - 1)
  if model.nv:
    # The mass matrix's diagonal: the last element of each CSR row.
    diagonal = data.M[model.M_rowadr + model.M_rownnz - 1]
    stat.meaninertia = _sequential_sum(diagonal) / model.nv


def _sets_springlength(default):
  """Whether an MJCF default class or one of its children sets a tendon
  `springlength` (which `Reshaper` does not resolve)."""
  return (default.tendon.springlength is not None
          or any(_sets_springlength(child) for child in default.default))


def _element_ids(physics, elements):
  if not elements:
    return np.zeros(0, int)
  return np.array(physics.bind(elements).element_id, int).reshape(-1)


class Reshaper:
  """Brings one compiled model to a fresh compile of its MJCF after an
  entity's dimensions changed (module docstring)."""

  def __init__(self, physics, entity, root_model):
    """Takes the pristine copy: call right after the compile.

    Args:
      physics: the `mjcf.Physics` just compiled from `root_model`.
      entity: the composer entity whose dimensions may change.
      root_model: the scene's root MJCF element (its tendons' spring lengths
        are recomputed).
    """
    self.model = physics.model.ptr
    self._pristine = copy.copy(self.model)
    self._entity = entity
    mjcf_model = entity.mjcf_model
    self._elements = {kind: tuple(mjcf_model.find_all(kind))
                      for kind in _COPIED}
    self._ids = {kind: _element_ids(physics, elements)
                 for kind, elements in self._elements.items()}
    self._spring_tendons = _element_ids(physics, [
        tendon for tendon in root_model.find_all('tendon')
        if tendon.springlength is None])
    self._supported = not (self.model.nflex
                           or _sets_springlength(root_model.default))
    self._data = None
    self._spec = None  # See `_compile_standalone`.

  def _compile_standalone(self):
    """The entity's MJCF compiled alone.

    The first call parses PyMJCF's XML of the entity into an `MjSpec` and
    keeps it; later calls set the `_SPEC_ATTRIBUTES` of its elements to the
    MJCF's values and compile it again, which spares PyMJCF's
    `to_xml_string` (most of the DLO's update). The values are the
    same doubles: PyMJCF writes floats with 17 significant digits, which
    read back exactly. Where an element takes a value from a default class
    other than the entity's root default, the XML path runs every time."""
    mjcf_model = self._entity.mjcf_model
    if self._spec is None or mjcf_model.default.default:
      self._spec = mujoco.MjSpec.from_string(mjcf_model.to_xml_string(),
                                             assets=mjcf_model.get_assets())
      return self._spec.compile()
    for kind, names in _SPEC_ATTRIBUTES.items():
      find = getattr(self._spec, kind)
      default = getattr(mjcf_model.default, kind, None)
      for element in self._elements[kind]:
        target = find(element.name)
        dclass = getattr(element, 'dclass', None)
        if (target is None or dclass not in (None, mjcf_model.default)
            or getattr(element, 'childclass', None) is not None):
          self._spec = None
          return self._compile_standalone()
        for name in names:
          value = getattr(element, name)
          if value is None and default is not None:
            value = getattr(default, name)
          if value is None:
            continue
          if np.ndim(value):
            full = np.array(getattr(target, name), dtype=float)
            full[:len(value)] = value
            value = full
          setattr(target, name, value)
    return self._spec.compile()

  def _standalone_ids(self, standalone):
    """The standalone model's ids of the entity's elements by kind, or None
    when its elements are not the compiled ones."""
    ids = {}
    for kind, elements in self._elements.items():
      if tuple(self._entity.mjcf_model.find_all(kind)) != elements:
        return None
      names = [element.name for element in elements]
      count = getattr(standalone, {'body': 'nbody', 'joint': 'njnt',
                                   'geom': 'ngeom', 'site': 'nsite'}[kind])
      if None in names or count != len(names) + (kind == 'body'):
        return None
      ids[kind] = np.array([mujoco.mj_name2id(standalone, _OBJECT_TYPES[kind],
                                              name) for name in names], int)
      if np.any(ids[kind] < 0):
        return None
    return ids

  def update(self):
    """Updates the model in place to a fresh compile of the current MJCF.

    Returns:
      True when done; False, with the model untouched, when the entity's
      structure is not the compiled one (a recompile is needed).
    """
    if not self._supported:  # Flexes, or spring lengths from defaults.
      return False
    standalone = self._compile_standalone()
    ids = self._standalone_ids(standalone)
    if ids is None:
      return False
    model = self._pristine
    bodies, standalone_bodies = self._ids['body'], ids['body']
    # Bounding-volume counts, and whether a body is "simple" (which decides
    # dof_simplenum too), are structure.
    for name in ('body_bvhnum', 'body_simple'):
      if not np.array_equal(getattr(model, name)[bodies],
                            getattr(standalone, name)[standalone_bodies]):
        return False
    for kind, fields in _COPIED.items():
      for name in fields:
        getattr(model, name)[self._ids[kind]] = getattr(
            standalone, name)[ids[kind]]
    for body, standalone_body in zip(bodies, standalone_bodies):
      count = standalone.body_bvhnum[standalone_body]
      start, standalone_start = (model.body_bvhadr[body],
                                 standalone.body_bvhadr[standalone_body])
      model.bvh_aabb[start:start + count] = standalone.bvh_aabb[
          standalone_start:standalone_start + count]
    if self._data is None:
      self._data = mujoco.MjData(model)
    data = self._data
    mujoco.mj_setConst(model, data)
    # What MuJoCo 4's compiler does after mj_setConst: the spring length of
    # a tendon without `springlength` is its length at qpos_spring, and the
    # statistics are those of qpos0.
    data.qpos[:] = model.qpos_spring
    mujoco.mj_kinematics(model, data)
    mujoco.mj_comPos(model, data)
    mujoco.mj_tendon(model, data)
    model.tendon_lengthspring[self._spring_tendons] = data.ten_length[
        self._spring_tendons, None]
    data.qpos[:] = model.qpos0
    mujoco.mj_fwdPosition(model, data)
    _set_statistics(model, data)
    copy_model(self.model, model)
    return True


def restart(physics):
  """Gives a `Physics` whose model was updated in place what a new one of
  that model has: no rendering contexts (they keep values of the model they
  were made from: shadow clipping and fog scale with `stat.extent`; the
  next render makes new ones) and its data reset."""
  # dm_control has no public call that frees the contexts but keeps the
  # physics.
  # pylint: disable=protected-access
  with physics._contexts_lock:
    if physics._contexts:
      physics._free_rendering_contexts()
  # pylint: enable=protected-access
  physics.reset()


class CompiledModel:
  """One compiled model, kept at a fresh compile of its MJCF as an entity's
  dimensions change.

  Args:
    physics: the `mjcf.Physics` just compiled (see `Reshaper`).
    entity: the entity whose dimensions may change.
    root_model: the scene's root MJCF element.
    dimensions: the entity's dimensions as compiled, any comparable value
      (the DLO tasks: length, radius and mass).
  """

  def __init__(self, physics, entity, root_model, dimensions):
    self._reshaper = Reshaper(physics, entity, root_model)
    self.dimensions = dimensions

  def update(self, physics, dimensions):
    """When `dimensions`, already set in the entity's MJCF, differ from the
    compiled ones: updates `physics`' model in place (`Reshaper.update`) and
    restarts it (`restart`).

    Raises:
      RuntimeError: the model cannot be updated in place (the entity's
        structure changed, or `physics` is not the one compiled); the
        message says to recompile instead.
    """
    if dimensions == self.dimensions:
      return
    reshaper = self._reshaper
    if not (reshaper.model is physics.model.ptr and reshaper.update()):
      raise RuntimeError(
          'The new dimensions of the entity cannot be set in the compiled '
          'model in place (its MJCF no longer has the compiled structure, or '
          'this is not the physics compiled last): recompile every episode, '
          'environment_kwargs={"recompile_mjcf_every_episode": True}.')
    restart(physics)
    self.dimensions = dimensions
