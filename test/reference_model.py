"""An independent implementation of paper Tables I-III for the tests (no pinocchio, no config).

The table values are typed in again from the paper, so a transcription error in
config/exo_tables.yaml shows up as a test failure.
"""

import numpy as np

ALPHA = np.array([0.0, np.pi / 2, np.pi / 2, 0.0])
A = np.array([0.0, 0.0, 0.0, 0.360])
D = np.array([0.0, 0.0, 0.0, 0.149])
OFFSET = np.array([0.0, -np.pi / 2, 0.0, -np.pi / 2])
MASS = np.array([0.692, 0.729, 0.782, 0.464])
COM = np.array([[-0.022, -0.118, 0.025], [0.0, -0.065, 0.119],
                [0.195, 0.0, 0.108], [0.014, 0.0, -0.017]])
INERTIA = 1e-3 * np.array([
    [[29, -0.1, -0.2], [-0.1, 1.6, 1.2], [-0.2, 1.2, 2.2]],
    [[7.3, 0.0, 0.0], [0.0, 4.2, 2.8], [0.0, 2.8, 3.5]],
    [[0.3, 0.0, -1.0], [0.0, 19.6, 0.0], [-1.0, 0.0, 19.7]],
    [[0.2, 0.0, 0.0], [0.0, 0.8, 0.0], [0.0, 0.0, 1.0]],
])
GRAVITY = np.array([0.0, 0.0, -9.81])
POINTS = {'elbow_ft': (2, np.array([0.25, 0.0, 0.0])),  # (link index 0..3, xyz in link)
          'hand_ft': (3, np.array([0.25, 0.0, 0.0])),
          'hand': (3, np.array([0.30, 0.0, 0.0]))}


def dh(alpha, a, theta, d):
    """Craig's modified D-H: RotX(alpha) TransX(a) RotZ(theta) TransZ(d)."""
    ca, sa, ct, st = np.cos(alpha), np.sin(alpha), np.cos(theta), np.sin(theta)
    return np.array([[ct, -st, 0.0, a],
                     [st * ca, ct * ca, -sa, -sa * d],
                     [st * sa, ct * sa, ca, ca * d],
                     [0.0, 0.0, 0.0, 1.0]])


def link_frames(q):
    """The four 4x4 transforms exo_base -> link_i."""
    T = np.eye(4)
    out = []
    for i in range(4):
        T = T @ dh(ALPHA[i], A[i], q[i] + OFFSET[i], D[i])
        out.append(T)
    return out


def point(q, name):
    """Position of a point frame in exo_base."""
    link, xyz = POINTS[name]
    T = link_frames(q)[link]
    return T[:3, :3] @ xyz + T[:3, 3]


def point_jacobian(q, link, xyz):
    """6x4 geometric Jacobian (linear; angular) of a point fixed on `link`."""
    frames = link_frames(q)
    p = frames[link][:3, :3] @ xyz + frames[link][:3, 3]
    J = np.zeros((6, 4))
    for j in range(link + 1):
        z, o = frames[j][:3, 2], frames[j][:3, 3]
        J[:3, j] = np.cross(z, p - o)
        J[3:, j] = z
    return J


def mass_matrix(q, armature=(0.0, 0.0, 0.0, 0.0)):
    """M(q) = sum_i m_i Jv^T Jv + Jw^T R I R^T Jw (about each CoG) + diag(armature)."""
    frames = link_frames(q)
    M = np.diag(armature).astype(float)
    for i in range(4):
        J = point_jacobian(q, i, COM[i])
        R = frames[i][:3, :3]
        M += MASS[i] * J[:3].T @ J[:3] + J[3:].T @ R @ INERTIA[i] @ R.T @ J[3:]
    return M


def gravity_torque(q):
    """g(q) = -sum_i Jv_ci^T m_i g_vec (generalized gravity, left-hand side sign)."""
    return -sum(point_jacobian(q, i, COM[i])[:3].T @ (MASS[i] * GRAVITY) for i in range(4))


def potential_energy(q):
    """V(q) = -sum_i m_i g_vec . p_ci."""
    frames = link_frames(q)
    return -sum(MASS[i] * GRAVITY @ (frames[i][:3, :3] @ COM[i] + frames[i][:3, 3])
                for i in range(4))


def coriolis_vector(q, qd, h=1e-5):
    """C(q,q') q' = Mdot q' - 1/2 d/dq (q'^T M q'), by central differences of mass_matrix."""
    Mdot = (mass_matrix(q + h * qd) - mass_matrix(q - h * qd)) / (2 * h)
    grad = np.zeros(4)
    for k in range(4):
        e = np.zeros(4)
        e[k] = h
        grad[k] = qd @ (mass_matrix(q + e) - mass_matrix(q - e)) @ qd / (2 * h)
    return Mdot @ qd - 0.5 * grad


def random_q(rng, n=1):
    """Random joint positions within the design limits, shape (n, 4)."""
    return rng.uniform([-1.57, -0.5, -1.57, 0.0], [1.57, 2.0, 1.57, 2.2], size=(n, 4))
