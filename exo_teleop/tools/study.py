"""Regenerate docs/simulation.md's study: every scenario and controller, figures + table.

Run: `make study` (or `python -m exo_teleop.tools.study --out docs/figures`).
"""

import argparse
from pathlib import Path

from ..core.sim import SimConfig, run_scenario
from . import plots


def _mm(x: float) -> str:
    return f'{1e3 * x:.2f}'


def main(argv=None) -> int:
    """Run the study, write figures to --out, print Markdown tables on stdout."""
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument('--out', default='docs/figures')
    parser.add_argument('--seed', type=int, default=0)
    args = parser.parse_args(argv)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    cfg = SimConfig(seed=args.seed)
    tracking_runs, rows = {}, []
    for mode in ('pd', 'pd_mo', 'rbf'):
        result, runs = run_scenario('tracking', cfg, mode)
        tracking_runs.update(runs)
        m = result['metrics']
        rows.append(f"| {mode} | {_mm(m['task_rms_m'])} | {_mm(m['task_rms_last5_m'])} | "
                    f"{_mm(m['task_max_m'])} |")
    plots.plot_tracking(tracking_runs, cfg, out)
    print('Tracking (hand point on the 5 cm circle, 20 s):\n')
    print('| controller | task RMS [mm] | RMS last 5 s [mm] | max [mm] |')
    print('|---|---|---|---|')
    print('\n'.join(rows))

    result, runs = run_scenario('transparency', cfg, 'rbf')
    plots.plot_scenario(result, runs, cfg, out)
    m = result['metrics']
    print('\nTransparency (admittance + RBF for t < 10 s, zero torque after):\n')
    print('| | cuff force RMS [N] | interaction torque RMS per joint [N m] |')
    print('|---|---|---|')
    for key in ('on', 'off'):
        torques = ', '.join(f'{v:.3f}' for v in m['interaction_torque_rms_Nm'][key])
        print(f"| {key} | {m['interaction_force_rms_N'][key]:.2f} | {torques} |")

    result, runs = run_scenario('estimation', cfg)
    plots.plot_scenario(result, runs, cfg, out)
    m = result['metrics']
    print('\nFriction estimation (circle under the RBF controller, observer alongside):\n')
    print('| estimator | t10 [s] | RMS error [N m] |')
    print('|---|---|---|')
    for key in ('mo', 'rbf'):
        print(f"| {key} | {m['t10_s'][key]:.3f} | {m['rms_error_Nm'][key]:.3f} |")
    print(f"\n(true friction RMS {m['friction_rms_Nm']:.2f} N m, motion onset "
          f"{m['onset_s']:.3f} s)")

    result, runs = run_scenario('transparency-compare', cfg)
    plots.plot_scenario(result, runs, cfg, out)
    forces = result['metrics']['interaction_force_rms_N']
    print('\nTransparency comparison (same arm motion, 20 s each):\n')
    print('| controller | cuff force RMS [N] | vs zero torque |')
    print('|---|---|---|')
    for key, value in forces.items():
        print(f'| {key} | {value:.2f} | {100 * (value / forces["zero"] - 1):+.0f} % |')
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
