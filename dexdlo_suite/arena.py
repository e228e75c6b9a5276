"""The arena: floor at a task's height, lights, named cameras, and the
scene-wide physics options (`assets/arena.xml`)."""

import os

from dm_control import composer

# Installed, the assets ship in the package (setup.py's package_data); in a
# checkout they are the repository's assets/. The package's copy is looked
# for first, so that an installed suite never reads an `assets/` folder that
# happens to lie beside it in site-packages.
_ARENA_XML = os.path.join(os.path.dirname(__file__), 'assets', 'arena.xml')
if not os.path.isfile(_ARENA_XML):
  _ARENA_XML = os.path.join(os.path.dirname(os.path.dirname(__file__)),
                            'assets', 'arena.xml')

CAMERAS = ('front', 'wide', 'top', 'side')


class DLOArena(composer.Arena):
  """Floor plane at `floor_height` (m, world z) and the rendering cameras."""

  def _build(self, floor_height=0.0, name='arena'):
    super()._build(name=name, xml_path=_ARENA_XML)
    self._floor = self._mjcf_root.find('geom', 'floor')
    self._floor.pos = [0.3, 0.0, floor_height]
    self._floor_height = floor_height

  @property
  def floor(self):
    return self._floor

  @property
  def floor_height(self):
    return self._floor_height
