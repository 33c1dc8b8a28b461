"""Rigid-body model of the exoskeleton (pinocchio), loaded from `config/exo.urdf`.

Dynamics sign convention (docs/model.md, Conventions), used everywhere in the package:

    M(q) q'' + C(q, q') q' + g(q) = tau_motor + tau_ext - tau_f

with tau_ext = J_elbow^T f_elbow + J_hand^T f_hand the torque the human applies (f: force and
moment applied by the arm on the exoskeleton at the sensor point, in `exo_base` axes) and
tau_f the joint (Bowden-cable) friction. Jacobians are LOCAL_WORLD_ALIGNED, linear rows first.

One `ExoModel` (the pinocchio Model, treated as constant) is shared; every user makes its own
`ModelState` (its own pinocchio Data and buffers) with `ExoModel.state()`.
"""

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from ..paths import config_path
from .tables import JOINT_NAMES, LINK_NAMES, N_JOINTS, POINT_FRAMES, check_vector

_LOWER_MASK = np.tri(N_JOINTS, k=-1, dtype=bool)  # strictly lower triangle


@dataclass(frozen=True)
class ModelParams:
    """Model options that the paper does not fix (all are assumptions, see docs/model.md)."""

    urdf_path: str = ''  # empty: config/exo.urdf
    gravity_m_s2: tuple = (0.0, 0.0, -9.81)  # in exo_base
    # point frames in their parent link [m]; None = as in the URDF (config/exo_tables.yaml:
    # elbow_ft on link_3 and hand_ft on link_4 at [0.25, 0, 0], hand on link_4 at [0.30, 0, 0])
    elbow_ft_xyz_m: tuple | None = None
    hand_ft_xyz_m: tuple | None = None
    hand_xyz_m: tuple | None = None
    armature_kgm2: tuple = (0.0, 0.0, 0.0, 0.0)  # reflected actuator inertia per joint

    def __post_init__(self):
        check_vector('gravity_m_s2', self.gravity_m_s2, 3)
        for name in POINT_FRAMES:
            if getattr(self, f'{name}_xyz_m') is not None:
                check_vector(f'{name}_xyz_m', getattr(self, f'{name}_xyz_m'), 3)
        armature = check_vector('armature_kgm2', self.armature_kgm2, N_JOINTS)
        if np.any(armature < 0.0):
            raise ValueError(f'armature_kgm2: must be >= 0, got {armature.tolist()}')


@dataclass(frozen=True)
class Violation:
    """A physical-consistency problem of one link's inertial data."""

    link: str
    problem: str


def check_link_inertia(link: str, mass_kg: float, inertia_kgm2: np.ndarray,
                       rel_tol: float = 1e-9) -> list[Violation]:
    """Check mass > 0, inertia (about the CoG) symmetric positive definite, triangle inequality.

    The triangle inequality of the principal moments (I_a <= I_b + I_c) holds for every real
    body; equality is a planar lamina, accepted within `rel_tol`.
    """
    found = []
    if not mass_kg > 0.0:
        found.append(Violation(link, f'mass {mass_kg:g} kg is not positive'))
    inertia = np.asarray(inertia_kgm2, dtype=float)
    if not np.allclose(inertia, inertia.T, rtol=0.0, atol=1e-12):
        found.append(Violation(link, 'inertia matrix is not symmetric'))
    moments = np.linalg.eigvalsh(0.5 * (inertia + inertia.T))
    if moments[0] <= 0.0:
        found.append(Violation(
            link, f'inertia not positive definite: principal moments {_fmt(moments)} kg m^2'))
    tol = rel_tol * max(moments.sum(), 1e-300)
    for k in range(3):
        others = moments.sum() - moments[k]
        if moments[k] > others + tol:
            found.append(Violation(
                link, f'triangle inequality violated: principal moment {moments[k]:.4g} > '
                f'{others:.4g} = sum of the other two (moments {_fmt(moments)} kg m^2)'))
    return found


def _fmt(values) -> str:
    return '[' + ', '.join(f'{v:.4g}' for v in values) + ']'


class ExoModel:
    """The pinocchio model of the exoskeleton with named joints and point frames."""

    def __init__(self, params: ModelParams = ModelParams()):
        self.params = params
        path = params.urdf_path or str(config_path('exo.urdf'))
        with open(path, encoding='utf-8') as f:
            self.model = pin.buildModelFromXML(f.read())
        if tuple(self.model.names[1:]) != JOINT_NAMES:
            raise ValueError(f'{path}: joints must be {JOINT_NAMES}, got '
                             f'{tuple(self.model.names[1:])}')
        self.model.gravity.linear = np.asarray(params.gravity_m_s2, dtype=float)
        self.model.armature = np.asarray(params.armature_kgm2, dtype=float)
        self.frame_ids = {name: self.model.getFrameId(name)
                          for name in ('exo_base', *LINK_NAMES, *POINT_FRAMES)}
        for name in POINT_FRAMES:
            xyz = getattr(params, f'{name}_xyz_m')
            if xyz is not None:
                frame = self.model.frames[self.frame_ids[name]]
                frame.placement = pin.SE3(np.eye(3), np.asarray(xyz, dtype=float))
                self.model.frames[self.frame_ids[name]] = frame
        self.violations = self._check_links()

    def _check_links(self) -> list[Violation]:
        found = []
        for joint_id, link in enumerate(LINK_NAMES, start=1):
            inertia = self.model.inertias[joint_id]
            found += check_link_inertia(link, inertia.mass, inertia.inertia)
        return found

    def state(self) -> 'ModelState':
        """Return a new ModelState (own pinocchio Data) for one user."""
        return ModelState(self)


class ModelState:
    """Per-user evaluation of the model terms at one (q, q').

    After `update(q, qd)` the attributes hold M, g, C, C q', C^T q', the sensor Jacobians and
    positions. They are this object's buffers: copy what you keep past the next update.
    """

    def __init__(self, exo: ExoModel):
        self.exo = exo
        self.model = exo.model
        self.data = exo.model.createData()
        self._fid_elbow = exo.frame_ids['elbow_ft']
        self._fid_hand = exo.frame_ids['hand_ft']
        self.M = np.zeros((N_JOINTS, N_JOINTS))  # [kg m^2], includes the armature
        self.g = self.data.g  # [N m] (a view into data, updated in place)
        self.C = np.zeros((N_JOINTS, N_JOINTS))  # Coriolis matrix, Mdot - 2C skew
        self.Cqd = np.zeros(N_JOINTS)  # [N m]
        self.CTqd = np.zeros(N_JOINTS)  # [N m]
        self.J_sensors = np.zeros((2, 6, N_JOINTS))  # [elbow_ft, hand_ft]
        self.J_elbow = self.J_sensors[0]  # views
        self.J_hand = self.J_sensors[1]
        self.J_lin = np.zeros((6, N_JOINTS))  # linear rows: elbow_ft 0-2, hand_ft 3-5
        # elbow_ft / hand_ft positions in exo_base [m]: views into data.oMf, updated in place
        self.p_elbow = self.data.oMf[self._fid_elbow].translation
        self.p_hand = self.data.oMf[self._fid_hand].translation

    def update(self, q: np.ndarray, qd: np.ndarray, coriolis: bool = True) -> 'ModelState':
        """Evaluate every term at (q [rad], qd [rad/s]); `coriolis=False` leaves C at zero."""
        model, data = self.model, self.data
        M = pin.crba(model, data, q)  # upper triangle only
        self.M[:] = M
        np.copyto(self.M, M.T, where=_LOWER_MASK)
        pin.computeGeneralizedGravity(model, data, q)  # into data.g = self.g
        if coriolis:
            C = pin.computeCoriolisMatrix(model, data, q, qd)
            self.C[:] = C
            np.dot(C, qd, out=self.Cqd)
            np.dot(qd, C, out=self.CTqd)
        return self.update_kinematics(q)

    def update_kinematics(self, q: np.ndarray) -> 'ModelState':
        """Frame placements and Jacobians at q [rad] only, with the sensor Jacobians and
        positions (M, g and C are left as they were): what a user that needs poses and
        Jacobians but no dynamics pays for (the simulated arm's cuff points, the teleop
        bridge)."""
        model, data = self.model, self.data
        pin.computeJointJacobians(model, data, q)
        pin.updateFramePlacements(model, data)
        self.J_elbow[:] = pin.getFrameJacobian(model, data, self._fid_elbow,
                                               pin.LOCAL_WORLD_ALIGNED)
        self.J_hand[:] = pin.getFrameJacobian(model, data, self._fid_hand,
                                              pin.LOCAL_WORLD_ALIGNED)
        self.J_lin[:3] = self.J_elbow[:3]
        self.J_lin[3:] = self.J_hand[:3]
        return self

    def sensor_torque(self, wrench_elbow_ft: np.ndarray, wrench_hand_ft: np.ndarray
                      ) -> np.ndarray:
        """Joint torque [N m] of the two sensor wrenches (paper eq. 4), at the last update.

        Each wrench is [f (N), m (N m)] that the arm applies on the exoskeleton, in the sensor's
        own frame (elbow_ft / hand_ft, as the F/T sensors report it). It is rotated into
        exo_base axes and mapped with the LOCAL_WORLD_ALIGNED Jacobian: J_e^T w_e + J_h^T w_h.
        """
        oMf = self.data.oMf
        # each wrench as rows [f; m]: rows @ R^T = (R f, R m) in exo_base, then J^T w as w @ J
        tau = (np.reshape(wrench_elbow_ft, (2, 3)) @ oMf[self._fid_elbow].rotation.T).ravel() \
            @ self.J_elbow
        tau += (np.reshape(wrench_hand_ft, (2, 3)) @ oMf[self._fid_hand].rotation.T).ravel() \
            @ self.J_hand
        return tau

    def frame_pose(self, name: str) -> np.ndarray:
        """4x4 homogeneous transform exo_base -> frame `name` at the last update (a copy)."""
        return np.array(self.data.oMf[self.exo.frame_ids[name]].homogeneous)

    def frame_jacobian(self, name: str) -> np.ndarray:
        """6x4 LOCAL_WORLD_ALIGNED Jacobian of frame `name` at the last update (a copy)."""
        return np.array(pin.getFrameJacobian(self.model, self.data, self.exo.frame_ids[name],
                                             pin.LOCAL_WORLD_ALIGNED))

    def potential_energy(self, q: np.ndarray) -> float:
        """Gravitational potential energy [J] at q (for tests and energy balances)."""
        return float(pin.computePotentialEnergy(self.model, self.data, q))
