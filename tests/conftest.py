"""Test configuration: rendering backend and the Menagerie model folder.

MUJOCO_GL must be set before anything imports mujoco; the Makefile sets it,
and this is the fallback for a bare `pytest`.
"""

import os

os.environ.setdefault('MUJOCO_GL', 'egl')
_SHARED_MENAGERIE = os.path.join(os.path.dirname(__file__), '..', '..',
                                 'shared', 'menagerie')
if 'MENAGERIE_ROOT' not in os.environ and os.path.isdir(_SHARED_MENAGERIE):
  os.environ['MENAGERIE_ROOT'] = os.path.abspath(_SHARED_MENAGERIE)
