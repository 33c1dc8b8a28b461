"""Which process holds a local port (Linux /proc), so that a bringup that finds the mock's
ports taken can say by whom instead of failing later with "stale: no data"."""

import os
import socket

PROC_TABLES = {'tcp': '/proc/net/tcp', 'udp': '/proc/net/udp'}
TCP_LISTEN = '0A'


def _inodes(proto: str, port: int) -> set[str]:
    """Socket inodes bound to `port` (TCP: listening only)."""
    found = set()
    try:
        with open(PROC_TABLES[proto]) as table:
            rows = list(table)[1:]
    except OSError:
        return found
    for row in rows:
        fields = row.split()
        local_port = int(fields[1].split(':')[1], 16)
        if local_port == port and (proto == 'udp' or fields[3] == TCP_LISTEN):
            found.add(fields[9])
    return found


def _command_line(pid: int) -> str:
    try:
        with open(f'/proc/{pid}/cmdline', 'rb') as f:
            return f.read().replace(b'\0', b' ').decode(errors='replace').strip()
    except OSError:
        return '?'


def port_holder(proto: str, port: int) -> tuple[int, str] | None:
    """(pid, command line) of a process holding `port` (proto 'tcp' or 'udp'), else None."""
    inodes = _inodes(proto, port)
    if not inodes:
        return None
    for pid in filter(str.isdigit, os.listdir('/proc')):
        try:
            fds = os.listdir(f'/proc/{pid}/fd')
        except OSError:
            continue
        for fd in fds:
            try:
                target = os.readlink(f'/proc/{pid}/fd/{fd}')
            except OSError:
                continue
            if target.startswith('socket:[') and target[8:-1] in inodes:
                return int(pid), _command_line(int(pid))
    return None


def taken(proto: str, port: int) -> bool:
    """Whether 127.0.0.1:port cannot be bound now."""
    kind = socket.SOCK_STREAM if proto == 'tcp' else socket.SOCK_DGRAM
    with socket.socket(socket.AF_INET, kind) as s:
        if proto == 'tcp':
            s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            s.bind(('127.0.0.1', port))
        except OSError:
            return True
    return False


def check_free(ports: list[tuple[str, int, str]]) -> None:
    """Raise ValueError naming the holder of the first (proto, port, what) that is taken."""
    for proto, port, what in ports:
        if not taken(proto, port):
            continue
        holder = port_holder(proto, port)
        who = (f'pid {holder[0]} ({holder[1][:160]}); an earlier session? `kill {holder[0]}`'
               if holder else 'a process this user cannot see')
        raise ValueError(f'{what}: 127.0.0.1:{port}/{proto} is already taken by {who}')
