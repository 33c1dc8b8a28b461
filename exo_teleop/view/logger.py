"""The session as Rerun entities (one code path for a live session and for a bag).

Input is plain data (the command converts ROS messages, so no ROS type appears here); output
goes to one `rerun.RecordingStream`, on the `ros_time` timeline (the message's header stamp,
seconds since the epoch).

Entities:
- `world/exo`: the exoskeleton posed by /exo/joint_states (link origins as a line strip, in
  exo_base [m]); `world/arm`: the mock's human arm (/mock/truth/arm_joint_states, same model);
- `world/forces/<topic>`: the cuff forces (and the follower's, in teleoperation) as arrows at
  their frames (scene.SceneParams.newton_to_m metres per newton);
- `plots/<topic>/<field>/<joint>`: every JointState field of every topic, one scalar series
  per joint (so every recorded /exo topic is there, whether a view shows it or not);
  `plots/<topic>/force|torque/<axis>` for wrenches; `plots/loop/*` the loop's rate and state
  age from /diagnostics; `diagnostics`: WARN and ERROR statuses as text.

The scalar series are kept and sent as columns by `flush()` (one `send_columns` per series
instead of one `log` per value): a bag at its end (or every BATCH_ROWS values), a live session
once a second. One chunk per value is more than a browser's viewer can take in beside a
1 kHz session, and logging a 12 s bag of ~100k messages one value at a time takes about a
minute on a 2-core host. The 3-D scene is posed at most
`SceneParams.pose_hz` times a second per entity (a screen shows no more).
"""

import numpy as np
import rerun as rr
import rerun.blueprint as rrb

from ..core.model import ExoModel
from .scene import SceneParams, Skeleton, force_arrow, joint_vector

TIMELINE = 'ros_time'
EXO_COLOR, ARM_COLOR = (40, 120, 220), (230, 150, 40)
FORCE_COLORS = {'/exo/ft/elbow': (220, 50, 50), '/exo/ft/hand': (200, 40, 160),
                '/teleop/follower/wrench': (40, 180, 80)}
LOOP_STATUSES = ('rt_loop: loop', 'motor_driver: loop')  # the loop topology, else the driver
LOOP_KEYS = ('rate_hz', 'state_age_p50_ms', 'state_age_p99_ms')
LEVELS = {1: 'WARN', 2: 'ERROR'}
BATCH_ROWS = 200_000  # buffered scalar values that trigger a flush (bounded memory)


def entity(topic: str) -> str:
    """'/exo/ft/hand' -> 'exo/ft/hand'."""
    return topic.strip('/')


# the time-series panels the view opens with: (title, the series under plots/ they show)
PANELS = (
    ('joint position vs reference [rad]', ('exo/joint_states/position',
                                           'exo/reference/position')),
    ('torque: commanded vs measured [N m]', ('exo/command/effort', 'exo/joint_states/effort')),
    ('friction: estimate vs truth [N m]', ('exo/observer/friction/effort',
                                           'mock/truth/friction/effort')),
    ('interaction torque: estimate vs truth [N m]', ('exo/external_torque/effort',
                                                     'mock/truth/external_torque/effort')),
    ('loop: rate [Hz], state age [ms]', ('loop',)))
PANEL_SERIES = tuple(f'plots/{path}/' for _, paths in PANELS for path in paths)
# the topics the 3-D scene draws (joint_state, wrench, pose)
SCENE_TOPICS = ('/exo/joint_states', '/mock/truth/arm_joint_states', *FORCE_COLORS,
                '/teleop/leader/pose')


def shown_topics() -> tuple[str, ...]:
    """The topics the PANELS plot (`loop` is /diagnostics) or the 3-D scene draws."""
    plotted = ['/diagnostics' if path == 'loop' else '/' + path.rsplit('/', 1)[0]
               for _, paths in PANELS for path in paths]
    return tuple(dict.fromkeys([*SCENE_TOPICS, *plotted]))


def blueprint() -> rrb.Blueprint:
    """The layout the view opens with: the 3-D scene beside the PANELS."""
    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Spatial3DView(name='exoskeleton (exo_base, m)', origin='/world'),
            rrb.Vertical(*(rrb.TimeSeriesView(name=name, origin='/plots',
                                              contents=[f'/plots/{p}/**' for p in paths])
                           for name, paths in PANELS)),
            column_shares=[2, 3]),
        collapse_panels=True)


class SessionLogger:
    """Logs the messages of one session to `recording` (see the module docstring)."""

    def __init__(self, recording: rr.RecordingStream, exo: ExoModel | None = None,
                 params: SceneParams | None = None, series: tuple[str, ...] | None = None):
        """series: only the scalar series under these paths (PANEL_SERIES: what the panels
        show); None: every series."""
        self.rec = recording
        self.series = series
        self._shown: dict[str, bool] = {}  # series path -> whether it is logged
        self._posed_s: dict[str, float] = {}  # scene entity -> stamp of its last pose [s]
        self._series: dict[str, tuple[list[float], list[float]]] = {}  # path: (times, values)
        self._buffered = 0
        self.params = params or SceneParams()
        exo = exo or ExoModel()
        self.exo_pose = Skeleton(exo)
        self.arm_pose = Skeleton(exo)
        self.logged: dict[str, int] = {}  # topic -> messages logged
        self.unposed = 0  # joint states the view could not pose from (names missing)
        self._levels: dict[str, int] = {}
        self.rec.log('world', rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)

    def _count(self, topic: str) -> None:
        self.logged[topic] = self.logged.get(topic, 0) + 1

    def _pose_due(self, path: str, stamp_s: float) -> bool:
        """Whether the scene entity `path` is posed at stamp_s (at most pose_hz per second;
        a stamp earlier than the last one, a bag's other session say, always is)."""
        last = self._posed_s.get(path)
        if last is not None and 0.0 <= stamp_s - last < 1.0 / self.params.pose_hz:
            return False
        self._posed_s[path] = stamp_s
        return True

    def _scalar(self, path: str, stamp_s: float, value: float) -> None:
        """One value of a series at stamp_s, kept for the next flush."""
        if self.series is not None:
            shown = self._shown.get(path)
            if shown is None:
                shown = self._shown[path] = path.startswith(self.series)
            if not shown:
                return
        times, values = self._series.setdefault(path, ([], []))
        times.append(stamp_s)
        values.append(value)
        self._buffered += 1
        if self._buffered >= BATCH_ROWS:
            self.flush()

    def flush(self) -> None:
        """Send the buffered scalar series, one column per series."""
        for path, (times, values) in self._series.items():
            # as datetime64 [ns], rounded as rerun rounds one time (a list of floats is
            # converted one by one in Python: a third of a bag's time in the view)
            stamps = np.round(np.asarray(times) * 1e9).astype(np.int64).astype('datetime64[ns]')
            self.rec.send_columns(path, indexes=[rr.TimeColumn(TIMELINE, timestamp=stamps)],
                                  columns=rr.Scalars.columns(scalars=values))
        self._series.clear()
        self._buffered = 0

    def joint_state(self, topic: str, stamp_s: float, names, position, velocity,
                    effort) -> None:
        self.rec.set_time(TIMELINE, timestamp=stamp_s)
        self._count(topic)
        base = f'plots/{entity(topic)}'
        for field, values in (('position', position), ('velocity', velocity),
                              ('effort', effort)):
            if len(values) == len(names):
                for name, value in zip(names, values, strict=True):
                    self._scalar(f'{base}/{field}/{name}', stamp_s, float(value))
        if topic in ('/exo/joint_states', '/mock/truth/arm_joint_states'):
            q = joint_vector(names, position)
            if q is None:
                self.unposed += 1
                return
            exo = topic == '/exo/joint_states'
            pose = self.exo_pose if exo else self.arm_pose
            pose.update(q)
            path = 'world/exo' if exo else 'world/arm'
            if not self._pose_due(path, stamp_s):
                return
            points = pose.points()
            color = EXO_COLOR if exo else ARM_COLOR
            self.rec.log(path, rr.LineStrips3D([points], colors=[color], radii=0.006))
            self.rec.log(f'{path}/joints', rr.Points3D(points, colors=[color], radii=0.012))

    def wrench(self, topic: str, stamp_s: float, frame_id: str, force, torque) -> None:
        self.rec.set_time(TIMELINE, timestamp=stamp_s)
        self._count(topic)
        base = f'plots/{entity(topic)}'
        for kind, values in (('force', force), ('torque', torque)):
            for axis, value in zip('xyz', values, strict=True):
                self._scalar(f'{base}/{kind}/{axis}', stamp_s, float(value))
        if frame_id in ('elbow_ft', 'hand_ft'):
            R, origin = self.exo_pose.sensor_pose(frame_id)
        elif frame_id == 'exo_base' and topic == '/teleop/follower/wrench':
            # the follower's contact force, mapped into exo_base by the bridge, at the hand
            R, origin = np.eye(3), self.exo_pose.points()[-1]
        else:
            return
        path = f'world/forces/{entity(topic)}'
        if not self._pose_due(path, stamp_s):
            return
        vector = force_arrow(R, force, self.params)
        self.rec.log(path,
                     rr.Arrows3D(origins=[origin], vectors=[vector],
                                 colors=[FORCE_COLORS.get(topic, (120, 120, 120))]))

    def pose(self, topic: str, stamp_s: float, position) -> None:
        self.rec.set_time(TIMELINE, timestamp=stamp_s)
        self._count(topic)
        path = f'world/{entity(topic)}'
        if self._pose_due(path, stamp_s):
            self.rec.log(path, rr.Points3D([position], radii=0.025))

    def array(self, topic: str, stamp_s: float, data) -> None:
        self.rec.set_time(TIMELINE, timestamp=stamp_s)
        self._count(topic)
        for i, value in enumerate(data):
            self._scalar(f'plots/{entity(topic)}/{i}', stamp_s, float(value))

    def diagnostics(self, topic: str, stamp_s: float, statuses) -> None:
        """statuses: [(name, level 0..3, message, {key: value})]."""
        self.rec.set_time(TIMELINE, timestamp=stamp_s)
        self._count(topic)
        for name, level, message, values in statuses:
            if name in LOOP_STATUSES:
                for key in LOOP_KEYS:
                    value = _number(values.get(key))
                    if value is not None:
                        self._scalar(f'plots/loop/{key}', stamp_s, value)
            if level != self._levels.get(name, 0) and level in LEVELS:
                self.rec.log('diagnostics', rr.TextLog(f'{name}: {message}',
                                                       level=LEVELS[level]))
            self._levels[name] = level


def _number(text) -> float | None:
    try:
        value = float(text)
    except (TypeError, ValueError):
        return None
    return value if np.isfinite(value) else None

