"""The bringup's processes: each child with its log file, started at its priority, dying with
the bringup; the view beside the session."""

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

from ..nodes.common import die_with_parent
from ..realtime import fifo_preexec
from . import view_cmd
from .bringup_plan import (
    LOCKSTEP_SETTLE_S,
    REMOTE_SIM_PRIORITY,
    SEPARATE,
    lockstep_schedule,
    loop_members,
    remote_sim_env,
)
from .ports import taken

STOP_GRACE_S = 5.0
LOOP_EXECUTOR = 'events'  # bench_loop: smaller worst gap and more cycles on time than single


def say(text: str) -> None:
    print(f'bringup: {text}', flush=True)


class Child:
    """One started process and its log file; it dies with the bringup."""

    def __init__(self, label: str, argv: list[str], log_path: Path, env: dict | None = None,
                 priority: int = 0):
        self.label = label
        self.log_path = log_path
        self._log = open(log_path, 'w', encoding='utf-8')  # noqa: SIM115 - closed in stop()
        self.proc = subprocess.Popen(  # noqa: PLW1509 - prctl and sched_setscheduler only
            argv, stdout=self._log, stderr=subprocess.STDOUT, start_new_session=True, env=env,
            preexec_fn=fifo_preexec(priority, die_with_parent(os.getpid())))

    def alive(self) -> bool:
        return self.proc.poll() is None

    def stop(self, grace_s: float = STOP_GRACE_S) -> int:
        """SIGINT, then SIGKILL after grace_s; returns the exit code."""
        if self.alive():
            self.proc.send_signal(signal.SIGINT)
            try:
                self.proc.wait(timeout=grace_s)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()
        self._log.close()
        return self.proc.returncode

    def tail(self, lines: int = 15) -> str:
        if not self._log.closed:
            self._log.flush()
        text = self.log_path.read_text(encoding='utf-8', errors='replace').splitlines()
        return '\n'.join(text[-lines:])


def start_children(args, names: list[str], params: Path, executor: str,
                   log_dir: Path) -> list[Child]:
    """The processes for `names` in the chosen topology (the view, with --view, last in the
    list but started first: the session starts once it subscribes, so that it shows all of
    it; a 2 s lockstep session was over before a view started beside it had seen a message)."""
    ros_args = ['--ros-args', '--params-file', str(params)]
    py = [sys.executable, '-m']
    view = start_view(args, py, log_dir) if getattr(args, 'view', False) else None
    if args.topology == 'loop':
        members = loop_members(args, names)
        own = [n for n in names if n not in members]
        compose = ['--topology', 'loop', '--executor', args.executor or LOOP_EXECUTOR]
        if args.lockstep:
            duration = LOCKSTEP_SETTLE_S + args.duration if args.duration else 0.0
            compose += ['--lockstep', '--speed', str(args.rate), '--duration', str(duration),
                        '--schedule', json.dumps(lockstep_schedule(args)),
                        '--timeline', str(log_dir / 'timeline.json')]
            if view is not None:  # the loop publishes to DDS itself: it waits for the view
                compose += ['--wait-subscriber', '/exo/joint_states']
    elif args.compose:
        members = [n for n in names if n not in SEPARATE]
        own = [n for n in names if n in SEPARATE]
        compose = ['--executor', executor]
    else:
        members, own = [], names
    children = [Child(name, py + [f'exo_teleop.nodes.{name}'] + ros_args,
                      log_dir / f'{name}.log',
                      env=remote_sim_env() if name == 'remote_sim' else None,
                      priority=REMOTE_SIM_PRIORITY if name == 'remote_sim' else 0)
                for name in own]
    if members:
        children.append(Child('compose', py + ['exo_teleop.nodes.compose', '--nodes',
                                               ','.join(members), *compose] + ros_args,
                              log_dir / 'compose.log'))
    return children + ([view] if view is not None else [])


VIEW_START_TIMEOUT_S = 60.0  # the view's imports and its viewer server, on a loaded host


def start_view(args, py: list[str], log_dir: Path) -> Child:
    """The view child, started and waited for until it says it subscribes ('view: live'),
    at most VIEW_START_TIMEOUT_S; the session starts after it either way."""
    grpc, web = view_ports(args)
    view = Child('view', py + ['exo_teleop.tools.cli', 'view', '--port', str(grpc),
                               '--web-port', str(web)], log_dir / 'view.log')
    say(f'view: open {view_cmd.viewer_url(grpc, web)[1]}')
    end = time.monotonic() + VIEW_START_TIMEOUT_S
    while view.alive() and time.monotonic() < end:
        if 'view: live' in view.log_path.read_text(encoding='utf-8', errors='replace'):
            say('view: live; starting the session')
            return view
        time.sleep(0.05)
    say(f'view: not live after {VIEW_START_TIMEOUT_S:.0f} s (exit code '
        f'{view.proc.poll()}); starting the session without waiting. Its last lines:\n'
        f'{view.tail()}')
    return view


def view_ports(args) -> tuple[int, int]:
    """--view-ports as (gRPC, web), checked free on 127.0.0.1."""
    try:
        grpc, web = (int(p) for p in args.view_ports.split(','))
    except ValueError:
        raise ValueError(f'--view-ports: two ports GRPC,WEB, got {args.view_ports!r}') from None
    for port in (grpc, web):
        if not 1 <= port <= 65535 or grpc == web:
            raise ValueError(f'--view-ports: two different ports 1..65535, got {args.view_ports}')
        if taken('tcp', port):
            raise ValueError(f'--view-ports: 127.0.0.1:{port} is taken')
    return grpc, web
