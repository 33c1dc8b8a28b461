"""`exo-teleop experiment tracking|estimation|transparency`: the paper's protocol (section V)
on the node graph, one recorded session per controller, one report against the paper and the
offline simulation.

- tracking (Fig. 8): the simulation study's circle with the arm detached, per controller.
- estimation (Fig. 7): the circle under rbf with the momentum observer alongside; both
  friction estimates against the measured motor torque and (mock) the true friction.
- transparency (Fig. 9): zero torque first, then admittance + each controller, every session
  over the same arm motion (mock / lockstep: the same scenario and seed; real hardware: the
  operator repeats it, prompted, with a countdown).
Each session is `exo-teleop bringup` (the loop topology) recorded to DIR/bags/<label>;
metrics come from the bags (tools/experiment_metrics.py); DIR/report.md and DIR/*.png.
"""

import json
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

from ..paths import config_path
from .experiment_report import figures, markdown, num
from .session_diagnostics import read_session_diagnostics

EXPERIMENTS = ('tracking', 'estimation', 'transparency')
HARDWARE = ('mock', 'lockstep', 'real')
CONTROLLERS = ('pd', 'pd_mo', 'rbf')
DEFAULT_DURATION_S = {'tracking': 20.0, 'estimation': 20.0, 'transparency': 12.0}
SETTLE_S = 2.0  # transparency: skip the first seconds after engaging (the sim: none)
VALID_COMMANDED = 0.9  # a controller session commands torque in at least this of its window
VALID_PLANT_DROPPED = 0.01  # the mock drops at most this fraction of its plant steps
APPROACH_S = 2.0  # tracking: trajectory.approach_s, then the circle (its 1 s ramp included)


def add_parser(sub, name: str) -> None:
    """Register the subcommand."""
    p = sub.add_parser(name, help="run one of the paper's experiments on the node graph",
                       description=__doc__.split('\n\n')[0])
    p.add_argument('experiment', choices=EXPERIMENTS)
    p.add_argument('--hardware', choices=HARDWARE, default='mock',
                   help='mock (real time), lockstep (simulated time, as fast as it goes), '
                        'real (a socketcan config; a checklist first)')
    p.add_argument('--controllers', default=','.join(CONTROLLERS),
                   help='comma-separated, of pd, pd_mo, rbf (estimation: rbf)')
    p.add_argument('--duration', type=float, help='seconds per session (default: tracking and '
                                                  'estimation 20, transparency 12)')
    p.add_argument('--seed', type=int, default=0, help='seed of the arm motion and the RBF')
    p.add_argument('--config', default=str(config_path('bringup.yaml')),
                   help='bringup parameter file')
    p.add_argument('--set', action='append', default=[], metavar='NODE.PARAM=VALUE',
                   help='passed to every bringup')
    p.add_argument('--out', required=True, help='output directory (bags, report.md, figures)')
    p.add_argument('--json', action='store_true', help='only the result JSON on stdout')
    p.add_argument('--simulation', choices=('both', 'wire', 'none'), default='both',
                   help='the offline simulation the report compares with: the protocol in '
                        '`exo-teleop sim` without and with the wire (both, the default), only '
                        'with it, or none (faster; its columns then say -)')
    p.add_argument('--jobs', type=int, default=1,
                   help='lockstep only: sessions run at once, each on a ROS domain of its own '
                        '(ROS_DOMAIN_ID, +1, ...); default 1')
    p.set_defaults(run=run)


# -- sessions -------------------------------------------------------------------------------
def sessions(args) -> list[tuple[str, list[str]]]:
    """(label, bringup arguments) of every session, in order."""
    controllers = [c for c in args.controllers.split(',') if c]
    unknown = sorted(set(controllers) - set(CONTROLLERS))
    if unknown or not controllers:
        raise ValueError(f'--controllers: must be some of {CONTROLLERS}, got {controllers}')
    if args.experiment == 'tracking':
        return [(c, ['--reference', 'trajectory', '--scenario', 'detached', '--mode', c])
                for c in controllers]
    if args.experiment == 'estimation':
        return [('rbf', ['--reference', 'trajectory', '--scenario', 'detached', '--mode',
                         'rbf'])]
    arm = ['--reference', 'admittance', '--scenario', 'sinusoid']
    return [('zero', arm + ['--mode', 'zero'])] + [(c, arm + ['--mode', c])
                                                    for c in controllers]


def check_hardware(args) -> None:
    """--hardware real needs a socketcan config; mock / lockstep need a mock one."""
    from .bringup import load_config
    config = load_config(args.config)
    interface = config.get('motor_driver', {}).get('can_interface', 'socketcan')
    if args.hardware == 'real' and interface != 'socketcan':
        raise ValueError(f'--hardware real: --config {args.config} has motor_driver.'
                         f'can_interface {interface!r}; the real motors need socketcan')
    if args.hardware != 'real' and interface == 'socketcan':
        raise ValueError(f'--hardware {args.hardware}: --config {args.config} drives the real '
                         'motors (can_interface socketcan); use --hardware real')


def safety_checklist(args, config: dict, label: str, first: bool) -> None:
    """Real hardware: the checklist and limits once, a prompt and countdown every session."""
    driver = config.get('motor_driver', {})
    if first:
        say(args, 'REAL HARDWARE. Before every session:')
        say(args, '  - emergency stop within reach of a second person; motor power via it')
        say(args, '  - ' + ('the arm OUT of the cuffs (the exoskeleton moves on its own)'
                            if args.experiment != 'transparency'
                            else 'the operator strapped in, ready to repeat the motion'))
        say(args, f'  - limits: {driver.get("torque_limit_nm", 20.0)} N m, '
                  f'{driver.get("velocity_limit_rad_s", 1.0)} rad/s, watchdog '
                  f'{driver.get("command_timeout_s", 0.02)} s; Ctrl-C disables the motors '
                  'first')
    answer = input(f'session {label}: type "yes" to start: ')
    if answer.strip().lower() != 'yes':
        raise KeyboardInterrupt
    for k in (3, 2, 1):
        say(args, f'  {k}')
        time.sleep(1.0)


def run_session(args, label: str, extra: list[str], out: Path, duration_s: float,
                domain_id: int | None = None) -> dict:
    """One bringup (on ROS domain `domain_id`, default the environment's); returns its bag,
    enable time [s on the bag's clock] and end time."""
    bag, logs = out / 'bags' / label, out / 'logs' / label
    argv = [sys.executable, '-m', 'exo_teleop.tools.cli', 'bringup', '--config', args.config,
            '--duration', f'{duration_s:g}', '--record', str(bag), '--log-dir', str(logs),
            '--set', f'mock_hardware.seed={args.seed}',
            '--set', f'controller.rbf.seed={args.seed}', *extra]
    if args.hardware == 'lockstep':
        argv += ['--lockstep', '--rate', '0']
    for item in args.set:
        argv += ['--set', item]
    env = None if domain_id is None else {**os.environ, 'ROS_DOMAIN_ID': str(domain_id)}
    proc = subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                            env=env)
    found = {'lines': [], 'enabled': None}

    def read():
        for line in proc.stdout:
            found['lines'].append(line.rstrip())
            if 'motors enabled' in line and found['enabled'] is None:
                found['enabled'] = time.time()
    reader = threading.Thread(target=read, daemon=True)
    reader.start()
    try:
        code = proc.wait()
    except KeyboardInterrupt:
        proc.send_signal(signal.SIGINT)  # the bringup disables the motors first
        proc.wait(timeout=60)
        raise
    reader.join(timeout=5)
    logs.mkdir(parents=True, exist_ok=True)
    (logs / 'bringup.log').write_text('\n'.join(found['lines']) + '\n')
    if code != 0:
        tail = '\n'.join(found['lines'][-15:])
        raise RuntimeError(f'session {label}: bringup exited with code {code}:\n{tail}')
    if args.hardware == 'lockstep':
        timeline = json.loads((logs / 'timeline.json').read_text())
        enabled, end = timeline['actions_s']['enable'], timeline['end_s']
    else:
        enabled, end = found['enabled'], found['enabled'] + duration_s
    return {'bag': str(bag), 'enabled_s': enabled, 'end_s': end}


# -- metrics --------------------------------------------------------------------------------
def session_metrics(experiment: str, session: dict, label: str) -> tuple[dict, dict, dict,
                                                                         dict]:
    """(metrics, loop figures, health, series) of one recorded session. Health: the motor
    faults in the window and the fraction of it that commanded torque; `valid` is False when
    the session did not run as asked (a fault, a controller that commanded torque less than
    VALID_COMMANDED of the time, or a mock plant that fell behind real time)."""
    from ..bag.reader import read_messages
    from ..core.model import ExoModel
    from . import experiment_metrics as em
    from .report_cmd import load_series
    messages = read_messages(session['bag'])  # once, for the series and the diagnostics
    series = load_series(session['bag'], messages)['series']
    start, end = session['enabled_s'], session['end_s']
    if experiment == 'tracking':
        metrics = em.tracking(series, start + APPROACH_S, end, ExoModel())
    elif experiment == 'estimation':
        metrics = em.estimation(series, start, end)
    else:
        metrics = em.transparency(series, start + SETTLE_S, end)
    diag = read_session_diagnostics(session['bag'], start, end, messages)
    dropped, starved = diag.plant_dropped, diag.starved_faults()
    commanded = em.commanded_fraction(series, start, end)
    problems = [f'fault: {f}' + (f' (the emulated motors gave no reply for '
                                 f'{diag.reply_gap_ms:.0f} ms: the host starved the mock)'
                                 if f in starved else '') for f in diag.faults]
    if label != 'zero' and (commanded or 0.0) < VALID_COMMANDED:
        problems.append(f'torque commanded in {100 * (commanded or 0.0):.0f} % of the window')
    if dropped is not None and dropped > VALID_PLANT_DROPPED:
        problems.append(f'the mock plant fell behind real time ({100 * dropped:.1f} % of its '
                        'steps dropped: the host is too slow for the simulation)')
    health = {'faults': diag.faults, 'driver_faults': diag.driver_faults(),
              'commanded_fraction': commanded,
              'plant_dropped_fraction': dropped, 'valid': not problems, 'problems': problems}
    return metrics, em.loop_stats(diag.loop), health, series


def collect(experiment: str, per_session: dict) -> dict:
    """The experiment's metric keys (docs/experiments.md), one value per controller (and zero)."""
    if experiment == 'tracking':
        keys = ('task_rms_m', 'task_rms_last5_m', 'task_max_m', 'joint_rms_rad')
        return {k: {c: m[k] for c, m in per_session.items()} for k in keys}
    if experiment == 'estimation':
        m = per_session['rbf']
        return {'t10_s': m['t10_s'], 'rms_error_Nm': m['rms_error_Nm']}
    keys = ('interaction_force_rms_N', 'interaction_torque_rms_Nm',
            'truth_interaction_force_rms_N', 'truth_interaction_torque_rms_Nm',
            'interaction_torque_rms_per_joint_Nm')
    return {k: {c: m.get(k) for c, m in per_session.items()} for k in keys}


def simulation(experiment: str, labels: list[str], duration_s: float, seed: int,
               wire: bool, n_centres: int) -> dict:
    """The offline simulation's numbers for the same protocol (`exo-teleop sim`), with the
    graph's RBF size (the paper: 100 centres in simulation, 50 on hardware)."""
    import numpy as np

    from ..core.sim import SimConfig, interaction_force_rms, override, run_scenario
    cfg = override(SimConfig(duration_s=duration_s, seed=seed),
                   {'wire': {'enabled': wire}, 'rbf': {'n_centres': n_centres}})
    if experiment == 'tracking':
        metrics = {c: run_scenario('tracking', cfg, c)[0]['metrics'] for c in labels}
        return {'task_rms_last5_m': {c: m['task_rms_last5_m'] for c, m in metrics.items()}}
    if experiment == 'estimation':
        m = run_scenario('estimation', cfg)[0]['metrics']
        return {'t10_s': m['t10_s'], 'rms_error_Nm': m['rms_error_Nm']}
    out = {'interaction_force_rms_N': {}, 'interaction_torque_rms_Nm': {}}
    from ..core.sim import ClosedLoop
    for label in labels:
        loop = ClosedLoop(cfg, label, attach_arm=True, use_admittance=(label != 'zero'))
        run = loop.run(duration_s)
        after = run.t_s >= SETTLE_S
        out['interaction_force_rms_N'][label] = interaction_force_rms(run, after)
        out['interaction_torque_rms_Nm'][label] = float(np.sqrt(np.mean(np.sum(
            run.tau_ext[after] ** 2, axis=1))))
    return out


def graph_rbf_centres(args) -> int:
    """rbf.n_centres of the controller in the bringup config (after --set), else its
    default (50, the paper's hardware figure)."""
    import yaml

    from .bringup import load_config
    value = load_config(args.config).get('controller', {}).get('rbf.n_centres', 50)
    for item in args.set:
        key, _, text = item.partition('=')
        if key == 'controller.rbf.n_centres':
            value = yaml.safe_load(text)
    return int(value)


def verdicts(experiment: str, metrics: dict, health: dict | None = None
             ) -> list[tuple[str, str, bool | None]]:
    """(what, value, holds) per check of the paper's claim; a check that involves a session
    that did not run as asked (health[label]['valid'] False) is not judged (holds None)."""
    checks = _checks(experiment, metrics)
    invalid = [c for c, h in (health or {}).items() if not h['valid']]
    out = []
    for what, value, holds, labels in checks:
        bad = [c for c in labels if c in invalid]
        if bad:
            value, holds = f'{value} (session {", ".join(bad)} did not run as asked)', None
        out.append((what, value, holds))
    return out


def _checks(experiment: str, metrics: dict) -> list[tuple[str, str, bool | None, tuple]]:
    """(what, value, holds, the sessions it involves) per check of the paper's claim."""
    out = []
    if experiment == 'tracking':
        rms = metrics['task_rms_last5_m']
        for other in ('pd_mo', 'rbf'):
            if 'pd' in rms and other in rms:
                ratio = rms['pd'] / rms[other]
                out.append((f'PD / {other} task RMS (last 5 s)', f'{ratio:.2f}x', ratio >= 2.0,
                            ('pd', other)))
    elif experiment == 'estimation':
        t10 = metrics['t10_s']
        mo, rbf = t10.get('mo'), t10.get('rbf')
        holds = None if mo is None else (rbf is None or mo < rbf)
        out.append(('t10 MO / RBF', f'{num(mo)} / {num(rbf)} s', holds, ('rbf',)))
    else:
        for key, name in (('interaction_torque_rms_Nm', 'interaction torque'),
                          ('interaction_force_rms_N', 'cuff force')):
            values = metrics[key]
            for c, v in values.items():
                if c == 'zero' or v is None or not values.get('zero'):
                    continue
                ratio = v / values['zero']
                out.append((f'{name} {c} / zero', f'{ratio:.2f}x', ratio <= 0.6, (c, 'zero')))
    return out


# -- report -----------------------------------------------------------------------------------
def run_parallel(args, planned: list, out: Path, duration_s: float) -> dict:
    """Lockstep sessions `args.jobs` at a time (simulated time: what one session computes does
    not depend on what runs beside it), job k on ROS domain ROS_DOMAIN_ID + k (mod 100), so
    that no two share DDS; returns run_session's result per label."""
    from concurrent.futures import ThreadPoolExecutor
    base = int(os.environ.get('ROS_DOMAIN_ID', '0'))
    free = list(range(min(args.jobs, len(planned))))
    lock = threading.Lock()

    def one(label: str, extra: list[str]) -> dict:
        with lock:
            slot = free.pop(0)
        try:
            say(args, f'session {label} ({duration_s:g} s, lockstep, domain '
                      f'{(base + slot) % 100})')
            return run_session(args, label, extra, out, duration_s, (base + slot) % 100)
        finally:
            with lock:
                free.append(slot)
    with ThreadPoolExecutor(max_workers=len(free)) as pool:
        futures = {label: pool.submit(one, label, extra) for label, extra in planned}
        return {label: future.result() for label, future in futures.items()}


def say(args, text: str) -> None:
    stream = sys.stderr if args.json else sys.stdout
    stream.write(f'experiment: {text}\n')
    stream.flush()


def run(args) -> int:
    """Run every session, compute, write the report (see the module docstring)."""
    check_hardware(args)
    if args.jobs < 1 or (args.jobs > 1 and args.hardware != 'lockstep'):
        raise ValueError(f'--jobs: must be >= 1, and more than 1 only with --hardware lockstep '
                         f'(real-time sessions must not share the host), got {args.jobs}')
    planned = sessions(args)
    duration_s = args.duration or DEFAULT_DURATION_S[args.experiment]
    if duration_s <= (APPROACH_S + 5.0 if args.experiment != 'transparency' else SETTLE_S + 1):
        raise ValueError(f'--duration: too short for {args.experiment} ({duration_s:g} s)')
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    config = {}
    if args.hardware == 'real':
        from .bringup import load_config
        config = load_config(args.config)
    info, per_session, series, loops, health = {}, {}, {}, {}, {}
    if args.jobs > 1 and args.hardware == 'lockstep':
        info = run_parallel(args, planned, out, duration_s)
    for k, (label, extra) in enumerate(planned):
        if label not in info:
            if args.hardware == 'real':
                safety_checklist(args, config, label, first=k == 0)
            say(args, f'session {label} ({duration_s:g} s, {args.hardware})')
            info[label] = run_session(args, label, extra, out, duration_s)
        per_session[label], loops[label], health[label], series[label] = session_metrics(
            args.experiment, info[label], label)
        for problem in health[label]['problems']:
            say(args, f'session {label} did not run as asked: {problem}')
    labels = list(per_session)
    n_centres = graph_rbf_centres(args)
    sim, sim_wire = {}, {}
    if args.simulation == 'both':
        sim = simulation(args.experiment, labels, duration_s, args.seed, False, n_centres)
    if args.simulation != 'none':
        sim_wire = simulation(args.experiment, labels, duration_s, args.seed, True, n_centres)
    metrics = collect(args.experiment, per_session)
    result = {'experiment': args.experiment, 'hardware': args.hardware,
              'config': {'file': args.config, 'duration_s': duration_s, 'seed': args.seed,
                         'controllers': labels, 'set': args.set, 'rbf_centres': n_centres},
              'metrics': metrics, 'bags': {c: i['bag'] for c, i in info.items()},
              'loop': loops, 'health': health, 'simulation': sim, 'simulation_wire': sim_wire}
    checks = verdicts(args.experiment, metrics, health)
    result['verdicts'] = [{'check': w, 'value': v, 'holds': h} for w, v, h in checks]
    written = figures(args.experiment, per_session, series, info, out)
    (out / 'report.md').write_text(markdown(result, sim, sim_wire, checks, written))
    (out / 'result.json').write_text(json.dumps(result, indent=1))
    if args.json:
        print(json.dumps({k: result[k] for k in ('experiment', 'hardware', 'config', 'metrics',
                                                 'bags', 'loop', 'health')}))
    else:
        print((out / 'report.md').read_text().split('\n![')[0])
        print(f'report: {out / "report.md"}')
    return 0
