"""A deployment's files in one directory: a CA, role certificates and the Zenoh
configurations, from the templates in config/zenoh/: through a router (router.json5 with its
access-control list, leader.json5, follower.json5) or direct (follower.json5 listening, with
the list, from follower-direct.json5; leader.json5 connecting to it, from
leader-direct.json5). For `bringup --teleop sim`, the benches and the tests."""

import json
import re
from pathlib import Path

from ..paths import config_path
from . import certs


def _template(name: str) -> Path:
    return config_path(f'zenoh/{name}.json5')


def write_config(template: str, out: Path, endpoint: str | list[str], certs_dir: str = 'certs',
                 acl: bool = True, insecure: bool = False) -> Path:
    """A copy of config/zenoh/<template>.json5 with its endpoint(s) and certificate folder
    replaced (JSON5 kept: comments stay)."""
    text = _template(template).read_text()
    endpoints = [endpoint] if isinstance(endpoint, str) else list(endpoint)
    text = re.sub(r'endpoints: \[[^\]]*\]', f'endpoints: {json.dumps(endpoints)}', text,
                  count=1)
    text = text.replace('"certs/', f'"{certs_dir}/')
    if not acl:
        text = text.replace('enabled: true,\n    default_permission', 'enabled: false,\n'
                            '    default_permission')
    if insecure:
        text = text.replace('{\n  mode:', '{\n  metadata: { insecure: true },\n  mode:', 1)
    out.write_text(text)
    return out


def make_deployment(out: Path, router_endpoints: list[str], hosts: list[str],
                    names: tuple = ('router', 'leader', 'follower')) -> Path:
    """CA + role certificates under out/certs, router.json5, leader.json5, follower.json5 in
    out; clients connect to the first router endpoint."""
    cert_dir = out / 'certs'
    certs.make_ca(cert_dir)
    for name in names:
        role = name if name in certs.ROLES else 'leader'
        certs.make_role(cert_dir, cert_dir, role, name, hosts)
    write_config('router', out / 'router.json5', router_endpoints)
    for side in ('leader', 'follower'):
        write_config(side, out / f'{side}.json5', router_endpoints[0])
    return out


def make_direct_deployment(out: Path, endpoint: str, hosts: list[str],
                           names: tuple = ('leader', 'follower'), acl: bool = True) -> Path:
    """CA + role certificates under out/certs; follower.json5 listening on endpoint (the
    follower's certificate names hosts), leader.json5 connecting to it; no router."""
    cert_dir = out / 'certs'
    certs.make_ca(cert_dir)
    for name in names:
        certs.make_role(cert_dir, cert_dir, name if name in certs.ROLES else 'leader', name,
                        hosts)
    write_config('follower-direct', out / 'follower.json5', endpoint, acl=acl)
    write_config('leader-direct', out / 'leader.json5', endpoint)
    return out


def local_sim_link(config: dict, out: Path) -> list[str] | None:
    """`bringup --teleop sim` with teleop_bridge.remote = zenoh and no zenoh_config: a
    deployment of this session on 127.0.0.1 (a CA, certificates, a router on a free port)
    in `out`, the bridge's and remote_sim's parameters set to it; returns the router's
    command line (argv after `python -m`), or None when there is nothing to do."""
    bridge = config.setdefault('teleop_bridge', {})
    if bridge.get('remote') != 'zenoh' or bridge.get('zenoh_config'):
        return None
    import socket
    with socket.socket() as s:
        s.bind(('127.0.0.1', 0))
        port = s.getsockname()[1]
    make_deployment(out, [f'tls/127.0.0.1:{port}'], ['127.0.0.1', 'localhost'])
    bridge['zenoh_config'] = str(out / 'leader.json5')
    config.setdefault('remote_sim', {}).update(remote='zenoh',
                                               zenoh_config=str(out / 'follower.json5'))
    return ['exo_teleop.tools.cli', 'link', 'router', '--config', str(out / 'router.json5')]
