"""What every multi-host test needs: the `ip` command, and whether network namespaces can be
made here (root, iproute2, a kernel that allows them)."""

import os
import shutil
import subprocess


def ip(*args):
    subprocess.run(['ip', *args], check=True, capture_output=True, text=True)


def why_not(probe: str) -> str:
    """'' when a namespace can be made here (tried with one named `probe`), else why not."""
    if os.geteuid() != 0:
        return 'needs root (ip netns, veth)'
    if shutil.which('ip') is None:
        return 'needs the ip tool (iproute2)'
    try:
        ip('netns', 'add', probe)
        ip('netns', 'del', probe)
    except (subprocess.CalledProcessError, OSError) as err:
        return f'cannot create a network namespace: {err}'
    return ''
