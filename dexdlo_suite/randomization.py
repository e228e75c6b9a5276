"""Domain randomization and its success-driven curriculum, as pure pieces.

Paper Sec. "Experiment Setup": the DLO parameters (Table "DLO parameter
randomization range"), the hand-DLO placement (Table "Hand-DLO Placement")
and Gaussian observation and action noise (Table "Std of Gaussian Noise")
widen with the number of successes the task has seen:

- below `RANDOMIZATION_START` successes nothing varies and there is no noise;
- parameters are drawn uniformly from a range that starts at the range
  centre at `RANDOMIZATION_START` successes and widens linearly until it is
  the table's full range at `FULL_RANGE_SUCCESSES` successes;
- noise starts at `RANDOMIZATION_START` successes at `NOISE_START_FRACTION`
  of the table's sigma and rises linearly to 100 % after another
  `NOISE_RAMP_SUCCESSES` successes;
- the pulling weight starts at `WEIGHT_START_MASS` and gains
  `WEIGHT_MASS_STEP` per success, up to `props.MAX_WEIGHT_MASS`.

Everything here is a function of a success count and, for draws, of the
`random_state` composer hands the task. A draw whose width is zero returns
the centre and consumes no random numbers, so a task below 10 successes is
bit for bit the task without randomization.
"""

import dataclasses
import math
import numbers
from typing import Mapping

import numpy as np

from dexdlo_suite import dlo as dlo_module
from dexdlo_suite import props

# --- The schedule (paper Sec. "Experiment Setup"). ---
RANDOMIZATION_START = 10  # successes before anything varies.
FULL_RANGE_SUCCESSES = 100  # successes at which the full range is reached.
NOISE_START_FRACTION = 0.01  # of sigma, at RANDOMIZATION_START successes.
NOISE_RAMP_SUCCESSES = 100  # successes from 1 % to 100 % of sigma.
# Pulling weight, kg (paper "Hand-DLO placement": "initialize the weight to
# 0.01kg and add 0.01kg to it after each success until 0.4kg").
WEIGHT_START_MASS = 0.01
WEIGHT_MASS_STEP = 0.01

# --- Gaussian noise sigma at 100 % (paper Table "Std of Gaussian Noise"). ---
# Keyed by the observable each applies to (tasks/observations.py OBSERVATION_NAMES).
OBSERVATION_NOISE_SIGMA = {
    'hand_joint_positions': 0.02,  # rad
    'hand_joint_velocities': 0.02,  # rad/s
    'dlo_keypoint_positions': 0.010,  # m (10 mm)
    'fingertip_positions': 0.003,  # m (3 mm)
}
ACTION_NOISE_SIGMA = 0.1  # rad, added to every joint target.


def _check_successes(successes):
  if (isinstance(successes, bool) or not isinstance(successes, numbers.Integral)
      or successes < 0):
    raise ValueError(f'The success count must be an integer >= 0, got '
                     f'{successes!r}.')
  return int(successes)


def range_fraction(successes):
  """Fraction of each parameter's full half-width used at this count.

  0 up to `RANDOMIZATION_START` successes, then linear to 1 at
  `FULL_RANGE_SUCCESSES`, and 1 beyond.
  """
  successes = _check_successes(successes)
  fraction = ((successes - RANDOMIZATION_START)
              / (FULL_RANGE_SUCCESSES - RANDOMIZATION_START))
  return float(min(max(fraction, 0.0), 1.0))


def noise_fraction(successes):
  """Fraction of the table's noise sigma used at this count.

  0 below `RANDOMIZATION_START` successes; `NOISE_START_FRACTION` at it,
  rising linearly to 1 at `RANDOMIZATION_START + NOISE_RAMP_SUCCESSES`.
  """
  successes = _check_successes(successes)
  if successes < RANDOMIZATION_START:
    return 0.0
  progress = min((successes - RANDOMIZATION_START) / NOISE_RAMP_SUCCESSES, 1.0)
  return float(NOISE_START_FRACTION + (1.0 - NOISE_START_FRACTION) * progress)


def weight_mass(successes):
  """The pulling weight's mass (kg) after this many successes."""
  successes = _check_successes(successes)
  return float(min(WEIGHT_START_MASS + WEIGHT_MASS_STEP * successes,
                   props.MAX_WEIGHT_MASS))


@dataclasses.dataclass(frozen=True)
class Range:
  """A parameter's full randomization range, centre +- half_width."""
  centre: float
  half_width: float

  def __post_init__(self):
    if not (math.isfinite(self.centre) and math.isfinite(self.half_width)):
      raise ValueError(f'A range needs a finite centre and half-width, got '
                       f'{self.centre!r} +- {self.half_width!r}.')
    if self.half_width < 0:
      raise ValueError(f'A range half-width must be >= 0, got '
                       f'{self.half_width!r}.')

  @property
  def low(self):
    return self.centre - self.half_width

  @property
  def high(self):
    return self.centre + self.half_width

  def bounds(self, fraction):
    """(low, high) of the range at `fraction` of its half-width."""
    fraction = _check_fraction(fraction)
    half_width = fraction * self.half_width
    return self.centre - half_width, self.centre + half_width

  def sample(self, random_state, fraction, size=None):
    """A uniform draw from `bounds(fraction)`.

    At zero width it returns the centre without touching `random_state`.
    """
    low, high = self.bounds(fraction)
    if high == low:
      return self.centre if size is None else np.full(size, self.centre)
    return random_state.uniform(low, high, size=size)


def _check_fraction(fraction):
  if not 0.0 <= fraction <= 1.0:
    raise ValueError(f'A range fraction must be in [0, 1], got {fraction!r}.')
  return float(fraction)


@dataclasses.dataclass(frozen=True)
class DLOParameters:
  """The DLO of one episode (units of `dlo.DLO`)."""
  radius: float  # m
  length: float  # m
  mass: float  # kg
  friction: float  # sliding friction coefficient
  stiffness: float  # N m / rad


def _paper_stiffness():
  # Paper Table "DLO parameter randomization range", N m / rad.
  half_widths = {'soft': 0.005, 'medium': 0.05, 'stiff': 0.5}
  return {kind: Range(dlo_module.STIFFNESS[kind], half_widths[kind])
          for kind in dlo_module.STIFFNESS}


@dataclasses.dataclass(frozen=True)
class Ranges:
  """All full ranges. The defaults are the paper's tables; the centres are
  the DLO defaults in `dlo.py`, which are the tables' centres."""
  radius: Range = Range(dlo_module.RADIUS, 0.003)  # m (20 +- 3 mm)
  length: Range = Range(dlo_module.LENGTH, 0.10)  # m
  mass: Range = Range(dlo_module.MASS, 0.025)  # kg (250 +- 25 g)
  friction: Range = Range(dlo_module.FRICTION, 0.2)
  stiffness: Mapping[str, Range] = dataclasses.field(
      default_factory=_paper_stiffness)  # N m / rad, by DLO type
  # Table "Hand-DLO Placement": each axis of the hand base, m, and each
  # component of every DLO ball joint's initial rotation vector, rad.
  hand_base_offset: Range = Range(0.0, 0.04)
  dlo_joint_angle: Range = Range(0.0, 0.02)

  def __post_init__(self):
    for name in ('radius', 'length', 'mass', 'friction'):
      _check_positive_range(name, getattr(self, name))
    missing = set(dlo_module.STIFFNESS) - set(self.stiffness)
    if missing:
      raise ValueError(f'Ranges.stiffness needs a range for every DLO type '
                       f'{sorted(dlo_module.STIFFNESS)}; missing '
                       f'{sorted(missing)}.')
    for kind, stiffness in self.stiffness.items():
      if stiffness.low < 0:
        raise ValueError(f'The {kind} stiffness range {stiffness.low} .. '
                         f'{stiffness.high} N m/rad goes below 0.')
    # The thickest DLO must fit its shortest segments (see dlo.DLO).
    segment = self.length.low / dlo_module.NUM_KEYPOINTS
    if 2 * self.radius.high >= segment:
      raise ValueError(
          f'The radius range reaches {self.radius.high} m, too thick for the '
          f'{segment:.4f} m segments of the shortest DLO ({self.length.low} m '
          f'/ {dlo_module.NUM_KEYPOINTS}): the diameter must stay smaller '
          'than a segment.')

  def sample_dlo(self, random_state, fraction, stiffness_type):
    """The DLO of one episode at this range fraction."""
    return DLOParameters(
        radius=float(self.radius.sample(random_state, fraction)),
        length=float(self.length.sample(random_state, fraction)),
        mass=float(self.mass.sample(random_state, fraction)),
        friction=float(self.friction.sample(random_state, fraction)),
        stiffness=float(self.stiffness[stiffness_type].sample(
            random_state, fraction)))


def _check_positive_range(name, value_range):
  if value_range.low <= 0:
    raise ValueError(f'The DLO {name} range {value_range.low} .. '
                     f'{value_range.high} must stay above 0 (a {name} is '
                     'positive).')


PAPER_RANGES = Ranges()


class Randomizer:
  """A task's success-driven randomization (paper Sec. "Experiment Setup"):
  the curriculum's success count and what the current episode drew from it.

  Args:
    stiffness_type: the DLO's type (a key of `dlo.STIFFNESS`).
    default_dlo: the `DLOParameters` of an episode without randomization.
    randomize: False turns all randomization and noise off.
    initial_successes: the success count the curriculum starts from.
    ranges: a `Ranges`; default the paper's tables.

  Raises:
    ValueError: a negative or non-integer success count, or `ranges` that
      are not a `Ranges`.
  """

  def __init__(self, stiffness_type, default_dlo, randomize=True,
               initial_successes=0, ranges=None):
    self.randomize = bool(randomize)
    try:
      self.curriculum = CurriculumState(initial_successes)
    except ValueError as error:
      raise ValueError(f'initial_successes: {error}') from None
    self.ranges = PAPER_RANGES if ranges is None else ranges
    if not isinstance(self.ranges, Ranges):
      raise ValueError(f'ranges must be a randomization.Ranges, got '
                       f'{type(ranges).__name__}.')
    self._stiffness_type = stiffness_type
    self.range_fraction = 0.0  # of the full ranges, this episode.
    self.noise_fraction = 0.0  # of the table's sigma, this episode.
    self.dlo = default_dlo  # this episode's DLOParameters.
    self.drawn = False  # whether `draw` ran for the coming episode.

  def draw(self, random_state):
    """Draws the next episode: its range and noise fractions from the
    success count, and its DLO."""
    successes = self.curriculum.successes
    self.range_fraction = (range_fraction(successes) if self.randomize
                           else 0.0)
    self.noise_fraction = (noise_fraction(successes) if self.randomize
                           else 0.0)
    if self.randomize:
      self.dlo = self.ranges.sample_dlo(random_state, self.range_fraction,
                                        self._stiffness_type)
    self.drawn = True

  def hand_base_offset(self, random_state):
    """Offset of the hand base from its default (the origin), m: each axis
    uniform in the episode's share of the table's range."""
    return np.asarray(self.ranges.hand_base_offset.sample(
        random_state, self.range_fraction, size=3), float)

  def dlo_joint_rotations(self, random_state, num_joints):
    """Initial rotation vectors (rad) of the DLO's ball joints: each
    component uniform in the episode's share of the table's range."""
    return np.asarray(self.ranges.dlo_joint_angle.sample(
        random_state, self.range_fraction, size=(num_joints, 3)), float)


@dataclasses.dataclass
class CurriculumState:
  """The curriculum's state: how many episodes ended in success.

  Serializable (`to_dict` / `from_dict`) so that a training checkpoint can
  save and restore it.
  """
  successes: int = 0

  def __post_init__(self):
    self.successes = _check_successes(self.successes)

  @property
  def range_fraction(self):
    return range_fraction(self.successes)

  @property
  def noise_fraction(self):
    return noise_fraction(self.successes)

  def to_dict(self):
    return {'successes': self.successes}

  @classmethod
  def from_dict(cls, data):
    fields = {field.name for field in dataclasses.fields(cls)}
    unknown = set(data) - fields
    if unknown:
      raise ValueError(f'Unknown CurriculumState fields {sorted(unknown)}; '
                       f'valid fields are {sorted(fields)}.')
    return cls(**data)
