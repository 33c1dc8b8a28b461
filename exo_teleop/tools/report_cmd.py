"""`exo-teleop report BAG --out DIR`: figures, metrics.json and report.md of a session."""

import json
from pathlib import Path

import numpy as np

from ..bag import cdr
from ..bag.reader import BagError, read_messages
from ..core.stats import percentiles
from ..core.tables import JOINT_NAMES

JOINT_TOPICS = ('/exo/joint_states', '/exo/command', '/exo/reference', '/mock/truth/friction',
                '/exo/observer/friction', '/mock/truth/external_torque', '/exo/external_torque',
                '/mock/truth/arm_joint_states', '/teleop/feedback_torque',
                '/exo/controller/rbf', '/mock/truth/joint_states')
WRENCH_TOPICS = ('/exo/ft/elbow', '/exo/ft/hand', '/mock/truth/wrench/elbow',
                 '/mock/truth/wrench/hand', '/teleop/follower/wrench')


def add_parser(sub, name: str) -> None:
    """Register the subcommand."""
    p = sub.add_parser(name, help='figures + metrics + Markdown summary of a recorded session')
    p.add_argument('bag', help='bag directory or .mcap file')
    p.add_argument('--out', required=True, help='output directory')
    p.add_argument('--split', type=float, metavar='S',
                   help='also give the metrics before / after S seconds from the bag start')
    p.set_defaults(run=run)


def _stamp(msg) -> float:
    return msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec


def _joint_state(m, classes: dict) -> tuple:
    """(stamp [s], names, position, velocity, effort) of a bag message: bag/cdr.py for a
    JointState, rclpy for another type on a joint topic."""
    if m.type == 'sensor_msgs/msg/JointState':
        return cdr.read_joint_state(m.data)
    msg = _deserialize(m, classes)
    return _stamp(msg), tuple(msg.name), msg.position, msg.velocity, msg.effort


def _wrench(m, classes: dict) -> tuple:
    """(stamp [s], (fx, fy, fz, tx, ty, tz)) of a bag message (as _joint_state)."""
    if m.type == 'geometry_msgs/msg/WrenchStamped':
        return cdr.read_wrench_stamped(m.data)
    msg = _deserialize(m, classes)
    f, tq = msg.wrench.force, msg.wrench.torque
    return _stamp(msg), (f.x, f.y, f.z, tq.x, tq.y, tq.z)


def _deserialize(m, classes: dict):
    from rclpy.serialization import deserialize_message

    from ..nodes.recorder import message_class
    cls = classes.get(m.type) or classes.setdefault(m.type, message_class(m.type))
    return deserialize_message(m.data, cls)


LINK_RTT = 'link round trip'  # series key: the Zenoh link's in-band round trip [ms]


def _link_rtt(m, classes: dict, t0: int, out: dict) -> None:
    """The teleop link's newest round trip (link_rtt_ms) from a /diagnostics message."""
    try:
        msg = _deserialize(m, classes)
    except Exception:  # noqa: BLE001 - a corrupt payload is skipped, not fatal
        return
    for st in msg.status:
        if st.name != 'teleop_bridge: link':
            continue
        value = next((v.value for v in st.values if v.key == 'link_rtt_ms'), None)
        if value is not None:
            out['t'].append((m.log_time_ns - t0) * 1e-9)
            out['stamp'].append(m.log_time_ns * 1e-9)
            out['values']['rtt_ms'].append(float(value))


def load_series(bag, messages: list | None = None) -> dict:
    """Per topic: t [s since the first message] and arrays (JointState in chain order);
    `messages`: the bag's, already read (read_messages), to read it only once. A payload that
    does not decode is skipped."""
    messages = read_messages(bag) if messages is None else messages
    t0 = messages[0].log_time_ns
    series, classes, counts, orders = {}, {}, {}, {}
    rtt = {'t': [], 'stamp': [], 'values': {'rtt_ms': []}}
    for m in messages:
        counts[m.topic] = counts.get(m.topic, 0) + 1
        if m.topic == '/diagnostics':
            _link_rtt(m, classes, t0, rtt)
            continue
        wrench = m.topic in WRENCH_TOPICS
        if not wrench and m.topic not in JOINT_TOPICS:
            continue
        try:
            decoded = _wrench(m, classes) if wrench else _joint_state(m, classes)
        except Exception:  # noqa: BLE001 - a corrupt payload is skipped, not fatal
            continue
        entry = series.setdefault(m.topic, {'t': [], 'stamp': [], 'values': {}})
        entry['t'].append((m.log_time_ns - t0) * 1e-9)
        entry['stamp'].append(decoded[0])
        if wrench:
            entry['values'].setdefault('wrench', []).append(decoded[1])
            continue
        names = decoded[1]
        order = orders.get(names)
        if order is None:
            index = {n: i for i, n in enumerate(names)}
            order = orders[names] = ([index[j] for j in JOINT_NAMES]
                                     if all(j in index for j in JOINT_NAMES) else ())
        if not order:
            continue
        for field, values in zip(('position', 'velocity', 'effort'), decoded[2:], strict=True):
            if len(values) == len(names):
                entry['values'].setdefault(field, []).append([values[i] for i in order])
    if rtt['t']:
        series[LINK_RTT] = rtt
    for entry in series.values():
        entry['t'] = np.asarray(entry['t'])
        entry['stamp'] = np.asarray(entry['stamp'])
        entry['values'] = {k: np.asarray(v) for k, v in entry['values'].items()}
    duration = (messages[-1].log_time_ns - t0) * 1e-9
    return {'series': series, 'counts': counts, 'duration_s': duration, 't0_unix_s': t0 * 1e-9}


def _rms(x: np.ndarray, axis=0):
    return np.sqrt(np.mean(np.square(x), axis=axis))


def metrics(data: dict) -> dict:
    """Numbers of the session (only what the bag has)."""
    s = data['series']
    out = {'duration_s': data['duration_s'], 'message_counts': data['counts']}
    js = s.get('/exo/joint_states')
    if js is not None and len(js['stamp']) > 2:
        period_ms = np.diff(js['stamp']) * 1e3
        period_ms = period_ms[period_ms > 0]
        span_s = js['t'][-1] - js['t'][0]  # the topic's own span (it may start late)
        out['joint_states_rate_hz'] = (len(js['t']) - 1) / max(span_s, 1e-9)
        out['loop_period_ms'] = percentiles(period_ms)
        if 'effort' in js['values']:
            out['measured_torque_rms_Nm'] = _rms(js['values']['effort']).tolist()
    for name in WRENCH_TOPICS:
        if name in s and 'wrench' in s[name]['values']:
            force = s[name]['values']['wrench'][:, :3]
            out[f'{name.rsplit("/", 1)[1]}_force_rms_N'] = float(_rms(np.linalg.norm(force,
                                                                                    axis=1)))
    for name in ('/mock/truth/external_torque', '/exo/external_torque'):
        if name in s and 'effort' in s[name]['values']:
            out['interaction_torque_rms_Nm'] = _rms(s[name]['values']['effort']).tolist()
            break
    fb = s.get('/teleop/feedback_torque')
    if fb is not None and 'effort' in fb['values']:
        out['feedback_torque_rms_Nm'] = _rms(fb['values']['effort']).tolist()
        out['feedback_torque_max_Nm'] = float(np.abs(fb['values']['effort']).max())
    contact = s.get('/teleop/follower/wrench')
    if contact is not None and 'wrench' in contact['values']:
        force = np.linalg.norm(contact['values']['wrench'][:, :3], axis=1)
        out['follower_contact_force_max_N'] = float(force.max())
        out['follower_contact_fraction'] = float(np.mean(force > 1e-6))
    if LINK_RTT in s:
        rtt = s[LINK_RTT]['values']['rtt_ms']
        out['link_rtt_ms'] = percentiles(rtt)
    ref = s.get('/exo/reference')
    if js is not None and ref is not None and 'position' in ref['values']:
        q_ref = np.column_stack([np.interp(js['t'], ref['t'], ref['values']['position'][:, j])
                                 for j in range(4)])
        out['joint_tracking_rms_rad'] = _rms(js['values']['position'] - q_ref).tolist()
    return out


def _window(entry: dict, start_s: float, end_s: float) -> np.ndarray:
    """Mask of the samples of a series whose header stamp [unix s] is in [start, end)."""
    return (entry['stamp'] >= start_s) & (entry['stamp'] < end_s)


def window_metrics(data: dict, start_s: float, end_s: float) -> dict:
    """Interaction, tracking and rate figures of one time window (unix seconds, by stamp).

    Interaction torque and cuff forces come from the mock's truth when recorded (exact),
    else from the F/T path (/exo/external_torque, /exo/ft/*).
    """
    s = data['series']
    out = {'start_s': start_s - data['t0_unix_s'], 'end_s': end_s - data['t0_unix_s']}
    js = s.get('/exo/joint_states')
    if js is not None:
        mask = _window(js, start_s, end_s)
        if mask.sum() > 1:
            out['joint_states_rate_hz'] = float((mask.sum() - 1) / (end_s - start_s))
    for name in ('/mock/truth/external_torque', '/exo/external_torque'):
        entry = s.get(name)
        if entry is not None and 'effort' in entry['values']:
            tau = entry['values']['effort'][_window(entry, start_s, end_s)]
            if len(tau):
                out['interaction_torque_rms_Nm'] = _rms(tau).tolist()
                out['interaction_torque_rms_norm_Nm'] = float(
                    _rms(np.linalg.norm(tau, axis=1)))
                out['interaction_torque_source'] = name
            break
    for prefix in ('/mock/truth/wrench/', '/exo/ft/'):
        entries = [s.get(prefix + n) for n in ('elbow', 'hand')]
        if all(e is not None and 'wrench' in e['values'] for e in entries):
            forces = [e['values']['wrench'][_window(e, start_s, end_s), :3] for e in entries]
            n = min(len(f) for f in forces)
            if n:
                stacked = np.hstack([forces[0][:n], forces[1][:n]])
                out['cuff_force_rms_N'] = float(np.sqrt(np.mean(np.sum(stacked ** 2, axis=1))))
            break
    if LINK_RTT in s:
        rtt = s[LINK_RTT]['values']['rtt_ms']
        out['link_rtt_ms'] = percentiles(rtt)
    ref = s.get('/exo/reference')
    if js is not None and ref is not None and 'position' in ref['values']:
        mask = _window(js, start_s, end_s)
        ref_mask = _window(ref, start_s, end_s)
        if mask.sum() > 1 and ref_mask.sum() > 1:
            q_ref = np.column_stack([np.interp(js['stamp'][mask], ref['stamp'][ref_mask],
                                               ref['values']['position'][ref_mask, j])
                                     for j in range(4)])
            out['joint_tracking_rms_rad'] = _rms(js['values']['position'][mask]
                                                 - q_ref).tolist()
    return out


def figures(data: dict, out: Path) -> list[tuple[str, str]]:
    """Write the PNGs; returns (file name, caption) pairs."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    s = data['series']
    written = []

    def joint_figure(name, caption, lines):
        present = [(topic, field, label) for topic, field, label in lines
                   if topic in s and field in s[topic]['values']]
        if not present:
            return
        fig, axes = plt.subplots(4, 1, figsize=(9, 8), sharex=True)
        for topic, field, label in present:
            for j, ax in enumerate(axes):
                ax.plot(s[topic]['t'], s[topic]['values'][field][:, j], lw=0.8, label=label)
        for j, ax in enumerate(axes):
            ax.set_ylabel(JOINT_NAMES[j])
            ax.grid(alpha=0.3)
        axes[0].legend(loc='upper right', fontsize=8, ncol=3)
        axes[0].set_title(caption)
        axes[-1].set_xlabel('t [s]')
        fig.tight_layout()
        fig.savefig(out / name, dpi=110)
        plt.close(fig)
        written.append((name, caption))

    joint_figure('joint_tracking.png', 'Joint positions [rad]', [
        ('/exo/joint_states', 'position', 'measured'), ('/exo/reference', 'position',
                                                        'reference'),
        ('/mock/truth/arm_joint_states', 'position', 'human arm (mock truth)')])
    joint_figure('motor_torques.png', 'Motor torques [N m]', [
        ('/exo/command', 'effort', 'commanded'), ('/exo/joint_states', 'effort', 'measured')])
    joint_figure('friction.png', 'Friction torque [N m]', [
        ('/mock/truth/friction', 'effort', 'true (mock)'),
        ('/exo/observer/friction', 'effort', 'momentum observer')])
    joint_figure('interaction_torque.png', 'Interaction torque J^T f [N m]', [
        ('/mock/truth/external_torque', 'effort', 'true (mock)'),
        ('/exo/external_torque', 'effort', 'from F/T')])
    wrenches = [n for n in WRENCH_TOPICS if n in s and 'wrench' in s[n]['values']]
    if wrenches:
        fig, ax = plt.subplots(figsize=(9, 3.5))
        for name in wrenches:
            force = np.linalg.norm(s[name]['values']['wrench'][:, :3], axis=1)
            ax.plot(s[name]['t'], force, lw=0.8, label=name)
        ax.set(xlabel='t [s]', ylabel='|f| [N]', title='Interaction forces at the cuffs')
        ax.legend()
        ax.grid(alpha=0.3)
        fig.tight_layout()
        fig.savefig(out / 'interaction_forces.png', dpi=110)
        plt.close(fig)
        written.append(('interaction_forces.png', 'Interaction forces at the cuffs [N]'))
    if LINK_RTT in s:
        fig, ax = plt.subplots(figsize=(9, 3.5))
        ax.plot(s[LINK_RTT]['t'], s[LINK_RTT]['values']['rtt_ms'], '.-', lw=0.8)
        ax.set(xlabel='t [s]', ylabel='round trip [ms]',
               title='Teleoperation link round trip (in-band, once a second)')
        ax.grid(alpha=0.3)
        fig.tight_layout()
        fig.savefig(out / 'link_round_trip.png', dpi=110)
        plt.close(fig)
        written.append(('link_round_trip.png', 'Teleoperation link round trip [ms]'))
    js = s.get('/exo/joint_states')
    if js is not None and len(js['stamp']) > 2:
        period_ms = np.diff(js['stamp']) * 1e3
        fig, ax = plt.subplots(figsize=(9, 3.5))
        ax.hist(np.clip(period_ms, 0, 10), bins=200, log=True)
        ax.set(xlabel='period between joint-state stamps [ms] (clipped at 10)', ylabel='count',
               title='Loop period')
        fig.tight_layout()
        fig.savefig(out / 'loop_period.png', dpi=110)
        plt.close(fig)
        written.append(('loop_period.png', 'Loop period histogram (joint-state stamps)'))
    return written


def markdown(bag, result: dict, written: list) -> str:
    """The summary page (figures embedded by relative path)."""
    lines = [f'# Session report: `{Path(bag).name}`', '',
             f'Duration {result["duration_s"]:.2f} s, '
             f'{sum(result["message_counts"].values())} messages on '
             f'{len(result["message_counts"])} topics.', '', '## Metrics', '',
             '| metric | value |', '|---|---|']
    for key, value in result.items():
        if key in ('message_counts', 'windows'):
            continue
        if isinstance(value, dict):
            value = ', '.join(f'{k} {v:.3f}' for k, v in value.items())
        elif isinstance(value, list):
            value = ', '.join(f'{v:.4f}' for v in value)
        elif isinstance(value, float):
            value = f'{value:.4f}'
        lines.append(f'| {key} | {value} |')
    if result.get('windows'):
        lines += ['', '## Windows', '', summary_table(result)]
    lines += ['', '## Topics', '', '| topic | messages |', '|---|---|']
    lines += [f'| `{t}` | {n} |' for t, n in sorted(result['message_counts'].items())]
    lines += ['', '## Figures', '']
    for name, caption in written:
        lines += [f'### {caption}', '', f'![{caption}]({name})', '']
    return '\n'.join(lines) + '\n'


def run(args) -> int:
    """Write figures, metrics.json and report.md into --out."""
    windows = None
    if args.split is not None:
        windows = {'before': (0.0, args.split), 'after': (args.split, float('inf'))}
    write(args.bag, args.out, windows, relative=True)
    return 0


def write(bag, out, windows: dict | None = None, relative: bool = False) -> dict:
    """Report of `bag` into directory `out`; windows {name: (start, end)} in unix seconds
    (or seconds from the bag start if relative). Returns the metrics."""
    out = Path(out)
    try:
        data = load_series(bag)
    except BagError as err:
        raise ValueError(str(err)) from None
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        raise ValueError(f'--out {out}: {err.strerror}') from None
    result = metrics(data)
    if windows:
        offset = data['t0_unix_s'] if relative else 0.0
        result['windows'] = {name: window_metrics(data, start + offset, end + offset)
                             for name, (start, end) in windows.items()}
    written = figures(data, out)
    (out / 'metrics.json').write_text(json.dumps(result, indent=2))
    (out / 'report.md').write_text(markdown(bag, result, written))
    print(f'report: {out / "report.md"} ({len(written)} figures, metrics.json)')
    return result


def summary_table(result: dict) -> str:
    """The printed table of `make demo`."""
    rows = [('loop rate (joint states) [Hz]', 'joint_states_rate_hz'),
            ('interaction torque RMS per joint [N m]', 'interaction_torque_rms_Nm'),
            ('interaction torque RMS norm [N m]', 'interaction_torque_rms_norm_Nm'),
            ('cuff force RMS (elbow+hand) [N]', 'cuff_force_rms_N'),
            ('joint tracking RMS (q_ref - q) [rad]', 'joint_tracking_rms_rad')]
    windows = result.get('windows', {})
    names = list(windows) or ['session']
    lines = ['| metric | ' + ' | '.join(names) + ' |', '|---|' + '---|' * len(names)]
    for label, key in rows:
        cells = []
        for name in names:
            value = (windows[name] if windows else result).get(key)
            cells.append(_fmt(value))
        lines.append(f'| {label} | ' + ' | '.join(cells) + ' |')
    return '\n'.join(lines)


def _fmt(value) -> str:
    if value is None:
        return '-'
    if isinstance(value, list):
        return ', '.join(f'{v:.3f}' for v in value)
    return f'{value:.3f}'
