"""`exo-teleop model`: rigid-body terms of Tables I-III at one (q, q') (no armature)."""

import argparse
import json
import math

import numpy as np

from ..core.model import ExoModel, ModelParams
from ..core.tables import JOINT_NAMES, LINK_NAMES, POINT_FRAMES, SENSOR_FRAMES


def joint_vector(text: str) -> np.ndarray:
    """argparse type: four comma-separated finite numbers."""
    parts = [p.strip() for p in text.split(',')]
    if len(parts) != len(JOINT_NAMES):
        raise argparse.ArgumentTypeError(
            f'expected {len(JOINT_NAMES)} comma-separated numbers, got {len(parts)}: {text!r}')
    try:
        values = [float(p) for p in parts]
    except ValueError:
        raise argparse.ArgumentTypeError(f'not a number in {text!r}') from None
    if not all(math.isfinite(v) for v in values):
        raise argparse.ArgumentTypeError(f'values must be finite, got {text!r}')
    return np.array(values)


def add_parser(sub, name: str) -> None:
    """Register the subcommand."""
    p = sub.add_parser(name, help='print M, g, C q\', FK and sensor Jacobians at q')
    p.add_argument('--q', type=joint_vector, help='joint positions Q1,Q2,Q3,Q4 [rad]')
    p.add_argument('--qd', type=joint_vector, help='joint velocities V1,V2,V3,V4 [rad/s]')
    p.add_argument('--json', action='store_true', help='one JSON object on stdout')
    p.add_argument('--check', action='store_true', help='physical-consistency report')
    p.add_argument('--urdf', default='', help='URDF file (default: config/exo.urdf)')
    p.set_defaults(run=run)


def evaluate(exo: ExoModel, q: np.ndarray, qd: np.ndarray) -> dict:
    """All terms of the `--json` contract at (q, qd), as plain lists."""
    state = exo.state().update(q, qd)
    return {
        'q': q.tolist(),
        'qd': qd.tolist(),
        'M': state.M.tolist(),
        'g': state.g.tolist(),
        'Cqd': state.Cqd.tolist(),
        'fk': {name: state.frame_pose(name).tolist() for name in (*LINK_NAMES, *POINT_FRAMES)},
        'J': {name: state.frame_jacobian(name).tolist() for name in SENSOR_FRAMES},
        'violations': [{'link': v.link, 'problem': v.problem} for v in exo.violations],
    }


def check_report(exo: ExoModel) -> str:
    """The consistency report in words."""
    lines = ['Physical consistency of the link inertial data (paper Tables II-III):']
    for joint_id, link in enumerate(LINK_NAMES, start=1):
        inertia = exo.model.inertias[joint_id]
        moments = np.linalg.eigvalsh(inertia.inertia)
        problems = [v.problem for v in exo.violations if v.link == link]
        status = 'VIOLATION' if problems else 'ok'
        lines.append(f'  {link}: {status:9s} mass {inertia.mass:.3f} kg, principal moments '
                     f'[{", ".join(f"{m * 1e3:.3f}" for m in moments)}] 1e-3 kg m^2')
        lines += [f'      - {p}' for p in problems]
    n = len(exo.violations)
    lines.append(f'{n} violation(s). The model is loaded as given; nothing was changed.')
    return '\n'.join(lines)


def _matrix_rows(name: str, rows, fmt='{:+.6f}') -> list[str]:
    out = [f'{name}:']
    out += ['  ' + ' '.join(fmt.format(v) for v in row) for row in rows]
    return out


def table_report(result: dict) -> str:
    """Readable text of `evaluate()`."""
    lines = ['q  [rad]   ' + ' '.join(f'{v:+.4f}' for v in result['q']),
             'qd [rad/s] ' + ' '.join(f'{v:+.4f}' for v in result['qd'])]
    lines += _matrix_rows('M(q) [kg m^2]', result['M'])
    lines.append('g(q) [N m]      ' + ' '.join(f'{v:+.6f}' for v in result['g']))
    lines.append("C(q,q') q' [N m] " + ' '.join(f'{v:+.6f}' for v in result['Cqd']))
    lines.append('frame positions in exo_base [m]:')
    for name, T in result['fk'].items():
        lines.append(f'  {name:9s} ' + ' '.join(f'{T[k][3]:+.4f}' for k in range(3)))
    for name, J in result['J'].items():
        lines += _matrix_rows(f'J_{name} (6x4, world-aligned, linear rows first)', J)
    lines.append(f"{len(result['violations'])} inertia violation(s); see --check")
    return '\n'.join(lines)


def run(args) -> int:
    """Print the model terms or the consistency report."""
    exo = ExoModel(ModelParams(urdf_path=args.urdf))
    if args.check:
        print(check_report(exo))
        return 0
    q = args.q if args.q is not None else np.zeros(len(JOINT_NAMES))
    qd = args.qd if args.qd is not None else np.zeros(len(JOINT_NAMES))
    result = evaluate(exo, q, qd)
    print(json.dumps(result) if args.json else table_report(result))
    return 0
