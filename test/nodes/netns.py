"""Two "hosts" on one machine: network namespaces joined by a veth pair (root only)."""

import subprocess
import uuid

import pytest
from namespaces import ip, why_not

TAG = uuid.uuid4().hex[:6]
NS = {'leader': f'exo_l_{TAG}', 'follower': f'exo_f_{TAG}'}
VETH = (f'exl{TAG}', f'exf{TAG}')
ADDR = {'leader': '10.231.7.1', 'follower': '10.231.7.2'}


def can_make_namespaces() -> str:
    """'' if this test can run, else why not."""
    return why_not(f'exo_probe_{TAG}')


@pytest.fixture
def two_hosts():
    reason = can_make_namespaces()
    if reason:
        pytest.skip(reason)
    try:
        for ns in NS.values():
            ip('netns', 'add', ns)
        ip('link', 'add', VETH[0], 'type', 'veth', 'peer', 'name', VETH[1])
        for (side, ns), dev in zip(NS.items(), VETH, strict=True):
            ip('link', 'set', dev, 'netns', ns)
            ip('-n', ns, 'addr', 'add', f'{ADDR[side]}/30', 'dev', dev)
            ip('-n', ns, 'link', 'set', dev, 'up')
            ip('-n', ns, 'link', 'set', 'lo', 'up')
            ip('-n', ns, 'route', 'add', '224.0.0.0/4', 'dev', dev)
        yield
    finally:
        for ns in NS.values():
            subprocess.run(['ip', 'netns', 'del', ns], capture_output=True)
