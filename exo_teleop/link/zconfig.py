"""The Zenoh configuration of a link end or a router: a standard Zenoh JSON5 file.

The file is what `zenohd -c FILE` reads too: `mode`, `connect/endpoints` or
`listen/endpoints`, `transport/link/tls` (root_ca_certificate, connect_/listen_certificate
and _private_key, enable_mtls), and for a router `access_control`. Zenoh refuses unknown
top-level keys, so the project's own settings live in Zenoh's free-form `metadata` object:

    metadata: { insecure: true }   // plaintext endpoints allowed (tests only; warned)

Relative file paths are resolved against the file's directory (zenohd resolves them
against its working directory: run it from there, or use absolute paths).

Key expressions follow zenoh-bridge-ros2dds: the ROS name without its leading '/', under
the optional `namespace` of the file (Zenoh's own session namespace, which is what the
bridge's `namespace: "/site"` produces on the wire: `site/teleop/leader/pose`).
"""

import json
from dataclasses import dataclass
from pathlib import Path

from cryptography.hazmat.primitives.asymmetric import ed25519

from . import certs

SECURE_PROTOCOLS = ('tls', 'quic')
TLS_KEY = 'transport/link/tls'
FILE_KEYS = ('root_ca_certificate', 'connect_certificate', 'connect_private_key',
             'listen_certificate', 'listen_private_key')
SIDES = ('leader', 'follower')
CONNECT_RETRY = {'period_init_ms': 100, 'period_max_ms': 500, 'period_increase_factor': 2}


class LinkConfigError(ValueError):
    """A configuration that cannot be used: one line, naming the file and the key."""


def ros_name_to_key(ros_name: str, namespace: str = '/') -> str:
    """zenoh-bridge-ros2dds's mapping (ros2_utils.rs ros2_name_to_key_expr): '/a/b' ->
    'a/b'; with namespace '/ns': 'ns/a/b'."""
    if not ros_name.startswith('/'):
        raise ValueError(f'not a fully qualified ROS name: {ros_name!r}')
    if namespace in ('', '/'):
        return ros_name[1:]
    return f'{namespace.strip("/")}/{ros_name[1:]}'


def key_to_ros_name(key: str, namespace: str = '/') -> str:
    """The inverse (key_expr_to_ros2_name): the namespace prefix removed when present."""
    if namespace not in ('', '/'):
        prefix = namespace.strip('/')
        if key.startswith(prefix + '/'):
            return key[len(prefix):]
    return '/' + key


def other_side(side: str) -> str:
    return SIDES[1 - SIDES.index(side)]


@dataclass
class LinkSettings:
    """A checked link configuration."""

    path: Path
    config: object  # zenoh.Config, paths resolved
    mode: str
    endpoints: list[str]
    insecure: bool
    namespace: str
    identity: certs.Identity | None  # this end's certificate (None: no certificate given)
    key: ed25519.Ed25519PrivateKey | None
    ca: object | None  # cryptography x509.Certificate
    cert_paths: dict  # name -> path of every certificate in the file


def _get(config, key, default=None):
    try:
        value = config.get_json(key)
    except Exception:  # noqa: BLE001 - zenoh raises on an absent key
        return default
    return default if value in (None, 'null') else json.loads(value)


def load_config(path: str | Path):
    """The zenoh.Config of a JSON5 file, relative paths resolved; LinkConfigError."""
    import zenoh
    path = Path(path)
    if not path.is_file():
        raise LinkConfigError(f'{path}: Zenoh configuration file missing')
    try:
        config = zenoh.Config.from_file(str(path))
    except Exception as err:  # noqa: BLE001 - zenoh's parse errors are one ZError
        first = str(err).strip().splitlines()[0] if str(err).strip() else type(err).__name__
        raise LinkConfigError(f'{path}: not a valid Zenoh configuration: {first}') from None
    tls = _get(config, TLS_KEY, {}) or {}
    for name in FILE_KEYS:
        if tls.get(name) and not Path(tls[name]).is_absolute():
            config.insert_json5(f'{TLS_KEY}/{name}', json.dumps(str(path.parent / tls[name])))
    return config


def _endpoints(config, mode: str) -> list[str]:
    prefixes = ('listen',) if mode == 'router' else ('connect', 'listen')
    return [e for prefix in prefixes for e in _endpoints_of(config, mode, prefix)]


def _certificate_prefixes(config, mode: str) -> list[str]:
    """Which certificate pairs an end presents: a router its listen pair; a link end the
    connect pair when it connects, the listen pair when it listens (a direct link's
    listening end), both when it does both."""
    if mode == 'router':
        return ['listen']
    out = [prefix for prefix in ('connect', 'listen') if _endpoints_of(config, mode, prefix)]
    return out or ['connect']


def _endpoints_of(config, mode: str, prefix: str) -> list[str]:
    value = _get(config, f'{prefix}/endpoints', [])
    if isinstance(value, dict):  # per-mode form: {router: [...], peer: [...]}
        value = value.get(mode, [])
    return list(value or [])


def check_endpoints(path: Path, endpoints: list[str], insecure: bool) -> None:
    if not endpoints:
        raise LinkConfigError(f'{path}: no endpoint (connect/endpoints or listen/endpoints)')
    for endpoint in endpoints:
        protocol = endpoint.split('/', 1)[0]
        if protocol not in SECURE_PROTOCOLS and not insecure:
            raise LinkConfigError(
                f'{path}: plaintext endpoint {endpoint!r} refused: use tls/ or quic/ '
                '(metadata: {insecure: true} allows it, for tests only)')


def load_link(path: str | Path, name: str, side: str | None = None) -> LinkSettings:
    """The settings of a link end (side leader | follower) or a router (side None): the
    file parsed, the endpoints and this end's certificate checked (CN = name)."""
    path = Path(path)
    config = load_config(path)
    mode = _get(config, 'mode', 'peer')
    if side is not None and mode not in ('client', 'peer'):
        raise LinkConfigError(f'{path}: mode {mode!r}: a link end is a client (or a peer)')
    if side is None and mode != 'router':
        raise LinkConfigError(f'{path}: mode {mode!r}: a router configuration needs '
                              'mode: "router"')
    metadata = _get(config, 'metadata', {}) or {}
    insecure = bool(metadata.get('insecure', False)) if isinstance(metadata, dict) else False
    endpoints = _endpoints(config, mode)
    check_endpoints(path, endpoints, insecure)
    tls = _get(config, TLS_KEY, {}) or {}
    paths = {k: Path(tls[k]) for k in FILE_KEYS if tls.get(k)}
    identity = key = ca = None
    for prefix in _certificate_prefixes(config, mode):
        if insecure and f'{prefix}_certificate' not in paths:
            continue
        for needed in ('root_ca_certificate', f'{prefix}_certificate', f'{prefix}_private_key'):
            if needed not in paths:
                raise LinkConfigError(f'{path}: {TLS_KEY}/{needed} is not set')
        if not insecure and tls.get('enable_mtls') is not True:
            raise LinkConfigError(f'{path}: {TLS_KEY}/enable_mtls must be true (mutual '
                                  'authentication: each side proves its role)')
        checked = certs.check_role_certificate(
            paths['root_ca_certificate'], paths[f'{prefix}_certificate'],
            paths[f'{prefix}_private_key'], name)
        if identity is not None and checked[0].fingerprint != identity.fingerprint:
            raise LinkConfigError(f'{path}: {TLS_KEY}/listen_certificate and '
                                  'connect_certificate differ: an end has one identity')
        identity, key = checked
        ca = certs.load_certificate(paths['root_ca_certificate'])
    if side is not None:
        config.insert_json5('connect/exit_on_failure', 'false')
        config.insert_json5('connect/retry', json.dumps(CONNECT_RETRY))
        config.insert_json5('scouting/multicast/enabled', 'false')
    namespace = _get(config, 'namespace', '/') or '/'
    return LinkSettings(path, config, mode, endpoints, insecure, namespace, identity, key,
                        ca, {k: v for k, v in paths.items() if k.endswith('certificate')})
