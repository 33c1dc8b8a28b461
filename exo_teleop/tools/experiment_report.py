"""The experiment's report: the figures (matplotlib, one PNG per figure) and report.md,
from the sessions' metrics, the offline simulation and the checks against the paper."""

from pathlib import Path

CLAIMS = {
    'tracking': ('Fig. 8: PD + MO and RBF track the circle better than PD',
                 'PD task RMS (last 5 s) >= 2x that of PD + MO and of RBF'),
    'estimation': ('Fig. 7: the momentum observer estimates the friction sooner than the '
                   'RBF network', 'MO reaches 10 % of the true friction sooner (t10)'),
    'transparency': ('Fig. 9: admittance + each controller: about 50 % lower interaction '
                     'than zero torque', 'interaction torque and cuff force <= 0.6x zero'),
}


def num(value, spec: str = '.3g') -> str:
    """A figure for a table: formatted, or '-' when missing."""
    return '-' if value is None else format(value, spec)


def figures(experiment: str, per_session: dict, series: dict, sessions_info: dict,
            out: Path) -> list[str]:
    """PNG figures in the manner of the paper's Figs. 7, 8 and 9."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    import numpy as np
    written = []
    if experiment == 'tracking':
        fig, ax = plt.subplots(figsize=(5, 5))
        for label, m in per_session.items():
            path = np.array(m['path_m'])
            ax.plot(path[:, 0], path[:, 1], label=label, lw=1)
        ref = np.array(next(iter(per_session.values()))['path_ref_m'])
        ax.plot(ref[:, 0], ref[:, 1], 'k--', lw=1, label='reference')
        ax.set(xlabel='y [m]', ylabel='z [m]', title='hand path, last 5 s (Fig. 8)')
        ax.axis('equal')
        ax.legend()
        name = 'tracking.png'
    elif experiment == 'estimation':
        s, info = series['rbf'], sessions_info['rbf']
        fig, axes = plt.subplots(4, 1, figsize=(8, 9), sharex=True)
        for j, ax in enumerate(axes):
            for topic, label, style in (('/exo/joint_states', 'measured motor torque', 'k-'),
                                        ('/mock/truth/friction', 'true friction', 'g-'),
                                        ('/exo/observer/friction', 'MO estimate', 'b-'),
                                        ('/exo/controller/rbf', 'RBF estimate', 'r-')):
                entry = s.get(topic)
                if entry is None:
                    continue
                mask = entry['stamp'] >= info['enabled_s']
                ax.plot(entry['stamp'][mask] - info['enabled_s'],
                        entry['values']['effort'][mask, j], style, lw=0.8, label=label)
            ax.set_ylabel(f'joint {j + 1} [N m]')
        axes[0].legend(fontsize=7, ncol=4)
        axes[-1].set_xlabel('time since enabling [s]')
        fig.suptitle('friction estimates (Fig. 7)')
        name = 'estimation.png'
    else:
        fig, ax = plt.subplots(figsize=(7, 4))
        labels = list(per_session)
        width = 0.8 / len(labels)
        for k, label in enumerate(labels):
            values = per_session[label].get('interaction_torque_rms_per_joint_Nm') or [0] * 4
            ax.bar(np.arange(4) + k * width, values, width, label=label)
        ax.set_xticks(np.arange(4) + 0.4 - width / 2, ['q1', 'q2', 'q3', 'q4'])
        ax.set(ylabel='RMS interaction torque [N m]', title='per joint and controller (Fig. 9)')
        ax.legend()
        name = 'transparency.png'
    fig.tight_layout()
    fig.savefig(out / name, dpi=110)
    plt.close(fig)
    written.append(name)
    return written


def markdown(result: dict, sim: dict, sim_wire: dict, checks: list, written: list) -> str:
    experiment = result['experiment']
    paper, criterion = CLAIMS[experiment]
    lines = [f'# Experiment: {experiment} ({result["hardware"]})', '',
             '| claim (paper) | criterion | check | this run | verdict |',
             '|---|---|---|---|---|']
    for what, value, holds in checks:
        verdict = 'n/a' if holds is None else ('holds' if holds else 'does not hold')
        lines.append(f'| {paper} | {criterion} | {what} | {value} | {verdict} |')
    lines += ['', '| metric | controller | this run | offline sim | sim --wire |',
              '|---|---|---|---|---|']
    for key, values in result['metrics'].items():
        if not isinstance(values, dict) or key.endswith('per_joint_Nm'):
            continue
        for c, v in values.items():
            if isinstance(v, list):
                continue
            lines.append(f'| {key} | {c} | {num(v)} | {num(sim.get(key, {}).get(c))} | '
                         f'{num(sim_wire.get(key, {}).get(c))} |')
    lines += ['', '| session | loop rate [Hz] | state age p50 / p99 [ms] | torque commanded '
              '[% of the window] | ran as asked | bag |', '|---|---|---|---|---|---|']
    for c, loop in result['loop'].items():
        health = result['health'][c]
        commanded = health['commanded_fraction']
        asked = 'yes' if health['valid'] else 'no: ' + '; '.join(health['problems'])
        lines.append(f'| {c} | {num(loop["rate_hz"], ".0f")} | '
                     f'{num(loop["state_age_ms_p50"], ".2f")} / '
                     f'{num(loop["state_age_ms_p99"], ".2f")} | '
                     f'{num(None if commanded is None else 100 * commanded, ".0f")} | {asked} | '
                     f'{result["bags"][c]} |')
    lines += [''] + [f'![{name}]({name})' for name in written]
    return '\n'.join(lines) + '\n'
