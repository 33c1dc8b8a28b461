"""What the live view draws, as plain numbers (numpy and the pinocchio model; no ROS, no Rerun).

Frames: every position is in exo_base [m]. A sensor's wrench is in its own frame (elbow_ft,
hand_ft: what the F/T driver publishes), so its force is rotated into exo_base before it is
drawn at the sensor's origin. Forces are drawn as arrows of `newton_to_m` metres per newton.
"""

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from ..core.model import ExoModel
from ..core.tables import JOINT_NAMES

SKELETON_FRAMES = ('exo_base', 'link_1', 'link_2', 'link_3', 'link_4', 'hand')


@dataclass(frozen=True)
class SceneParams:
    newton_to_m: float = 0.01  # arrow length per newton of force [m/N]
    pose_hz: float = 30.0  # the 3-D scene (skeletons, arrows) at most this often per entity


class Skeleton:
    """The exoskeleton's link origins at a joint configuration (pinocchio forward kinematics).

    One pinocchio Data of its own; `points(q)` returns a new (len(SKELETON_FRAMES), 3) array
    and `sensor_pose(name)` copies, so nothing returned points into Data."""

    def __init__(self, exo: ExoModel):
        self.model = exo.model
        self.data = exo.model.createData()
        self.frame_ids = [self.model.getFrameId(name) for name in SKELETON_FRAMES]
        self.sensor_ids = {name: self.model.getFrameId(name) for name in ('elbow_ft', 'hand_ft')}
        self.update(np.zeros(len(JOINT_NAMES)))

    def update(self, q_rad: np.ndarray) -> None:
        pin.framesForwardKinematics(self.model, self.data, np.asarray(q_rad, dtype=float))

    def points(self) -> np.ndarray:
        """Link origins [m] in exo_base at the last update, base to hand."""
        return np.array([self.data.oMf[i].translation for i in self.frame_ids])

    def sensor_pose(self, frame: str) -> tuple[np.ndarray, np.ndarray]:
        """(R exo_base<-sensor, origin [m] in exo_base) of elbow_ft or hand_ft (copies)."""
        baseMsensor = self.data.oMf[self.sensor_ids[frame]]
        return baseMsensor.rotation.copy(), baseMsensor.translation.copy()


def force_arrow(R_base_sensor: np.ndarray, force_sensor_n: np.ndarray,
                params: SceneParams = SceneParams()) -> np.ndarray:
    """The arrow vector [m] in exo_base of a force [N] given in the sensor frame."""
    return params.newton_to_m * (R_base_sensor @ np.asarray(force_sensor_n, dtype=float))


def joint_vector(names, values, order=JOINT_NAMES) -> np.ndarray | None:
    """values reordered to `order` by joint name; None when a joint is missing or the lengths
    differ (a message the view cannot pose from)."""
    if len(values) != len(names):
        return None
    by_name = dict(zip(names, values, strict=True))
    if any(name not in by_name for name in order):
        return None
    return np.array([by_name[name] for name in order], dtype=float)


class Decimator:
    """Keeps at most `hz` messages per second per topic (0 = keep all), by the time each one
    arrives; counts what it drops. Decides before a message is deserialized. Topics in
    `keep_all` (/diagnostics: a few per second, each node's own, and the errors among them)
    are never dropped."""

    def __init__(self, hz: float, keep_all: tuple[str, ...] = ('/diagnostics',)):
        self.keep_all = keep_all
        if not hz >= 0:
            raise ValueError(f'--hz: must be >= 0, got {hz}')
        self.period_s = 1.0 / hz if hz > 0 else 0.0
        self.next_s: dict[str, float] = {}
        self.kept: dict[str, int] = {}
        self.dropped: dict[str, int] = {}

    def keep(self, topic: str, t_s: float) -> bool:
        if topic in self.keep_all:
            self.kept[topic] = self.kept.get(topic, 0) + 1
            return True
        due = self.next_s.get(topic, -np.inf)
        if t_s + 1e-9 < due:
            self.dropped[topic] = self.dropped.get(topic, 0) + 1
            return False
        # the next slot one period on: from the slot, so that a jittery topic keeps `hz` on
        # average; from now after a gap longer than a period (no burst to catch up)
        late = not np.isfinite(due) or t_s - due > self.period_s
        self.next_s[topic] = (t_s if late else due) + self.period_s
        self.kept[topic] = self.kept.get(topic, 0) + 1
        return True

    def summary(self) -> str:
        """One line per topic: kept / dropped."""
        return '\n'.join(f'{topic}: kept {self.kept.get(topic, 0)}, dropped '
                         f'{self.dropped.get(topic, 0)}'
                         for topic in sorted(set(self.kept) | set(self.dropped)))
