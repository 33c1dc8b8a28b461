"""Hosts on one machine for the link tests: network namespaces in a star, each leaf joined
to the hub (the router's host) by a veth pair on a /30 of its own (root only; skipped with
the reason otherwise). Everything created is deleted at the end."""

import os
import subprocess
import uuid

import pytest
from namespaces import ip, why_not

TAG = uuid.uuid4().hex[:6]
LEAVES = ('leader', 'follower', 'intruder')
NS = {name: f'exo_{name[0]}{TAG}' for name in ('hub', *LEAVES)}
# leaf i: 10.233.i.2, the hub's side of its veth: 10.233.i.1
HUB_ADDR = {name: f'10.233.{i}.1' for i, name in enumerate(LEAVES, start=1)}
LEAF_ADDR = {name: f'10.233.{i}.2' for i, name in enumerate(LEAVES, start=1)}


@pytest.fixture
def star():
    reason = why_not(f'exo_p{TAG}')
    if reason:
        pytest.skip(reason)
    try:
        for ns in NS.values():
            ip('netns', 'add', ns)
            ip('-n', ns, 'link', 'set', 'lo', 'up')
        for i, leaf in enumerate(LEAVES, start=1):
            hub_dev, leaf_dev = f'eh{i}{TAG}', f'el{i}{TAG}'
            ip('link', 'add', hub_dev, 'type', 'veth', 'peer', 'name', leaf_dev)
            for dev, ns, addr in ((hub_dev, NS['hub'], HUB_ADDR[leaf]),
                                  (leaf_dev, NS[leaf], LEAF_ADDR[leaf])):
                ip('link', 'set', dev, 'netns', ns)
                ip('-n', ns, 'addr', 'add', f'{addr}/30', 'dev', dev)
                ip('-n', ns, 'link', 'set', dev, 'up')
        yield
    finally:
        for ns in NS.values():
            subprocess.run(['ip', 'netns', 'del', ns], capture_output=True)


def in_ns(host: str, argv: list[str], env: dict | None = None, **kwargs) -> subprocess.Popen:
    """argv in the namespace of `host`, output as text lines."""
    return subprocess.Popen(['ip', 'netns', 'exec', NS[host], *argv],
                            env=env or dict(os.environ), stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True, **kwargs)


def stop(proc: subprocess.Popen, sig=None, timeout_s: float = 20.0) -> None:
    """A signal (SIGTERM by default), then SIGKILL if it has not exited within timeout_s.
    Its output is read by its Output (not here: two readers of one pipe split the lines)."""
    import signal
    if proc.poll() is None:
        proc.send_signal(sig or signal.SIGTERM)
    try:
        proc.wait(timeout=timeout_s)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.wait()


class Output:
    """A process's output lines, read in a thread as they come."""

    def __init__(self, proc: subprocess.Popen):
        import threading
        self.proc, self.lines = proc, []
        self.thread = threading.Thread(target=self._read, daemon=True)
        self.thread.start()

    def _read(self):
        for line in self.proc.stdout:
            self.lines.append(line)

    def wait_for(self, text: str, timeout_s: float) -> float:
        """time.time() when a line containing text was seen (fails after timeout_s)."""
        import time
        end = time.monotonic() + timeout_s
        seen = 0
        while time.monotonic() < end:
            while seen < len(self.lines):
                if text in self.lines[seen]:
                    return time.time()
                seen += 1
            if self.proc.poll() is not None and seen >= len(self.lines):
                break
            time.sleep(0.02)
        raise AssertionError(f'no {text!r} in:\n' + ''.join(self.lines[-60:]))

    def text(self) -> str:
        self.thread.join(timeout=5.0)
        return ''.join(self.lines)
