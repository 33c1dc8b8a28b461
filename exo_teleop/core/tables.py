"""The exoskeleton's parameter tables (paper Tables I-III plus the design's limits and frames).

The values live in `config/exo_tables.yaml`; this module only loads and validates them.
"""

import functools
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import yaml

from ..paths import config_path
from .names import (  # noqa: F401 - the names, here too for every user of the tables
    BASE_FRAME,
    JOINT_NAMES,
    LINK_NAMES,
    N_JOINTS,
    POINT_FRAMES,
    SENSOR_FRAME_OF,
    SENSOR_FRAMES,
)


@dataclass(frozen=True, eq=False)
class FramePlacement:
    """A point frame fixed on a link: `parent` link name, `xyz_m` in the parent frame [m]."""

    parent: str
    xyz_m: np.ndarray


@dataclass(frozen=True, eq=False)
class JointLimits:
    """Joint position/speed/torque limits and the home posture.

    One source for every user: `default_limits()` reads them from config/exo_tables.yaml.
    """

    q_min_rad: np.ndarray
    q_max_rad: np.ndarray
    q_home_rad: np.ndarray
    velocity_limit_rad_s: float
    torque_limit_nm: float

    def __post_init__(self):
        for name in ('q_min_rad', 'q_max_rad', 'q_home_rad'):
            object.__setattr__(self, name, check_vector(name, getattr(self, name), N_JOINTS))
        if np.any(self.q_min_rad >= self.q_max_rad):
            raise ValueError('q_min_rad must be below q_max_rad for every joint')
        if np.any(self.q_home_rad < self.q_min_rad) or np.any(self.q_home_rad > self.q_max_rad):
            raise ValueError('q_home_rad must lie within [q_min_rad, q_max_rad]')
        check_positive('velocity_limit_rad_s', self.velocity_limit_rad_s)
        check_positive('torque_limit_nm', self.torque_limit_nm)


@dataclass(frozen=True, eq=False)
class ExoTables:
    """Modified D-H table, link inertial data, limits and point frames."""

    alpha_rad: np.ndarray
    a_m: np.ndarray
    d_m: np.ndarray
    theta_offset_rad: np.ndarray
    mass_kg: np.ndarray
    com_m: np.ndarray  # (4, 3), CoG in frame i
    inertia_kgm2: np.ndarray  # (4, 3, 3), about the CoG, frame-i axes
    limits: JointLimits
    frames: dict[str, FramePlacement]


def check_vector(name: str, value, size: int) -> np.ndarray:
    """Return `value` as a finite float vector of `size`, or raise ValueError naming it."""
    arr = np.asarray(value, dtype=float)
    if arr.shape != (size,):
        raise ValueError(f'{name}: expected {size} values, got shape {arr.shape}')
    if not np.all(np.isfinite(arr)):
        raise ValueError(f'{name}: values must be finite, got {arr.tolist()}')
    return arr


def check_positive(name: str, value: float, allow_zero: bool = False) -> float:
    """Return `value` if it is a finite positive (or non-negative) number, else raise."""
    value = float(value)
    if not np.isfinite(value) or value < 0.0 or (value == 0.0 and not allow_zero):
        bound = '>= 0' if allow_zero else '> 0'
        raise ValueError(f'{name}: must be finite and {bound}, got {value}')
    return value


def clip_inplace(x: np.ndarray, low, high) -> np.ndarray:
    """Clip x to [low, high] in place (2x cheaper than np.clip on 4-vectors) and return it."""
    np.maximum(x, low, out=x)
    return np.minimum(x, high, out=x)


@functools.cache
def default_limits() -> JointLimits:
    """The limits of config/exo_tables.yaml (loaded once)."""
    return load_tables().limits


def home_posture() -> tuple:
    """q_home [rad] of config/exo_tables.yaml, as a tuple (for dataclass defaults)."""
    return tuple(default_limits().q_home_rad.tolist())


def load_tables(path: str | Path | None = None) -> ExoTables:
    """Load `config/exo_tables.yaml` (or `path`) into an ExoTables."""
    path = Path(path) if path else config_path('exo_tables.yaml')
    raw = yaml.safe_load(path.read_text())
    dh = raw['dh']
    limits = raw['limits']
    frames = {
        name: FramePlacement(spec['parent'], check_vector(f'frames.{name}.xyz_m',
                                                          spec['xyz_m'], 3))
        for name, spec in raw['frames'].items()
    }
    com = np.asarray(raw['com_m'], dtype=float)
    inertia = np.asarray(raw['inertia_1e-3_kgm2'], dtype=float) * 1e-3
    if com.shape != (N_JOINTS, 3) or inertia.shape != (N_JOINTS, 3, 3):
        raise ValueError(f'{path}: com_m must be 4x3 and inertia 4x3x3')
    return ExoTables(
        alpha_rad=check_vector('dh.alpha_rad', dh['alpha_rad'], N_JOINTS),
        a_m=check_vector('dh.a_m', dh['a_m'], N_JOINTS),
        d_m=check_vector('dh.d_m', dh['d_m'], N_JOINTS),
        theta_offset_rad=check_vector('dh.theta_offset_rad', dh['theta_offset_rad'], N_JOINTS),
        mass_kg=check_vector('mass_kg', raw['mass_kg'], N_JOINTS),
        com_m=com,
        inertia_kgm2=inertia,
        limits=JointLimits(
            q_min_rad=np.asarray(limits['q_min_rad'], dtype=float),
            q_max_rad=np.asarray(limits['q_max_rad'], dtype=float),
            q_home_rad=np.asarray(limits['q_home_rad'], dtype=float),
            velocity_limit_rad_s=limits['velocity_limit_rad_s'],
            torque_limit_nm=limits['torque_limit_nm'],
        ),
        frames=frames,
    )
