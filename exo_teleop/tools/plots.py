"""Figures of the simulation study, in the style of the paper's Figs. 4, 5, 7 and 9."""

from pathlib import Path

import matplotlib

matplotlib.use('Agg')
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from ..core.kinematics import point_positions  # noqa: E402
from ..core.model import ExoModel  # noqa: E402
from ..core.tables import JOINT_NAMES  # noqa: E402
from ..core.trajectory import CirclePath  # noqa: E402


def _save(fig, path: Path) -> Path:
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def plot_tracking(runs: dict, cfg, out: Path) -> list[Path]:
    """Fig. 4 / 8: desired vs actual hand path in the y-z plane, and error over time."""
    exo = ExoModel(cfg.plant.model)
    fig, (ax_path, ax_err) = plt.subplots(1, 2, figsize=(11, 4.5))
    first = next(iter(runs.values()))
    desired = CirclePath(exo, cfg.circle).position(first.t_s)
    ax_path.plot(desired[:, 1], desired[:, 2], 'k--', lw=1.2, label='desired')
    for label, run in runs.items():
        hand = point_positions(exo, run.q, ('hand',))['hand']
        ax_path.plot(hand[:, 1], hand[:, 2], lw=1.0, label=label)
        ax_err.plot(run.t_s, 1e3 * np.linalg.norm(hand - desired, axis=1), lw=0.8, label=label)
    ax_path.set(xlabel='y [m]', ylabel='z [m]', title='hand path (exo_base y-z plane)')
    ax_path.axis('equal')
    ax_path.legend()
    ax_err.set(xlabel='t [s]', ylabel='task-space error [mm]', title='tracking error')
    ax_err.legend()
    ax_err.grid(alpha=0.3)
    return [_save(fig, out / 'tracking.png')]


def plot_transparency(runs: dict, cfg, out: Path) -> list[Path]:
    """Fig. 5: interaction torque per joint, admittance on then off at switch_off_s."""
    run = next(iter(runs.values()))
    fig, axes = plt.subplots(4, 1, figsize=(9, 8), sharex=True)
    for j, ax in enumerate(axes):
        ax.plot(run.t_s, run.tau_ext[:, j], lw=0.8)
        ax.axvline(cfg.switch_off_s, color='r', ls='--', lw=1)
        ax.set_ylabel(f'{JOINT_NAMES[j]}\n[N m]')
        ax.grid(alpha=0.3)
    axes[0].set_title(f'interaction torque: admittance + controller on, off (zero torque) '
                      f'after t = {cfg.switch_off_s:g} s')
    axes[-1].set_xlabel('t [s]')
    return [_save(fig, out / 'transparency.png')]


def plot_estimation(runs: dict, cfg, out: Path) -> list[Path]:
    """Fig. 7: true friction vs momentum-observer and RBF estimates per joint."""
    run = next(iter(runs.values()))
    fig, axes = plt.subplots(4, 1, figsize=(9, 8), sharex=True)
    for j, ax in enumerate(axes):
        ax.plot(run.t_s, run.tau_f[:, j], 'k', lw=1.0, label='true friction')
        ax.plot(run.t_s, run.tau_f_mo[:, j], lw=0.8, label='momentum observer')
        ax.plot(run.t_s, run.tau_rbf[:, j], lw=0.8, label='RBF W phi')
        ax.set_ylabel(f'{JOINT_NAMES[j]}\n[N m]')
        ax.grid(alpha=0.3)
    axes[0].legend(loc='upper right', ncol=3, fontsize=8)
    axes[0].set_title('friction torque estimation')
    axes[-1].set_xlabel('t [s]')
    return [_save(fig, out / 'estimation.png')]


def plot_compare(result: dict, runs: dict, cfg, out: Path) -> list[Path]:
    """Fig. 9: RMS interaction torque per joint and RMS cuff force per controller."""
    labels = list(runs)
    rms = np.array([np.sqrt(np.mean(runs[k].tau_ext ** 2, axis=0)) for k in labels])
    fig, (ax_t, ax_f) = plt.subplots(1, 2, figsize=(11, 4))
    width = 0.8 / len(labels)
    for i, label in enumerate(labels):
        ax_t.bar(np.arange(4) + i * width, rms[i], width, label=label)
    ax_t.set_xticks(np.arange(4) + 0.4 - width / 2, JOINT_NAMES)
    ax_t.set(ylabel='RMS interaction torque [N m]', title='per joint')
    ax_t.legend()
    forces = result['metrics']['interaction_force_rms_N']
    ax_f.bar(labels, [forces[k] for k in labels], color='tab:gray')
    ax_f.set(ylabel='RMS cuff force [N]', title='zero torque vs admittance + controller')
    return [_save(fig, out / 'transparency_compare.png')]


def plot_scenario(result: dict, runs: dict, cfg, out: Path) -> list[Path]:
    """Write the scenario's figures into `out`; returns their paths."""
    out.mkdir(parents=True, exist_ok=True)
    scenario = result['scenario']
    if scenario == 'tracking':
        return plot_tracking(runs, cfg, out)
    if scenario == 'transparency':
        return plot_transparency(runs, cfg, out)
    if scenario == 'estimation':
        return plot_estimation(runs, cfg, out)
    return plot_compare(result, runs, cfg, out)
