"""`exo-teleop link`: the teleoperation link across networks (Zenoh).

  certs --out DIR --ca                     a CA for the deployment (ca.pem, ca.key)
  certs --out DIR --role ROLE [--name N] [--host ADDR]... [--ca-dir D] [--days N]
                                           a role certificate signed by it (N.pem, N.key)
  router --config FILE                     host a Zenoh router from a standard JSON5 file
                                           (endpoints, TLS, access control); runs until
                                           Ctrl-C; `zenohd -c FILE` reads the same file
  status                                   the running bridge's link: state, peer, round
                                           trip, refusals, certificate days left

Private keys are written 0600. Exit code 2 with one line for a bad file or certificate.
"""

import sys
import time
from pathlib import Path

from ..link.certs import ROLES


class LinkCmdError(ValueError):
    """One line, exit code 2."""


def add_parser(sub, name: str) -> None:
    p = sub.add_parser(name, help='the teleoperation link: certificates, router, status',
                       description=__doc__.split('\n\n')[0])
    verbs = p.add_subparsers(dest='verb', required=True, parser_class=type(p))
    c = verbs.add_parser('certs', help='make a CA or a role certificate')
    c.add_argument('--out', required=True, help='directory to write to')
    c.add_argument('--ca', action='store_true', help='make the CA')
    c.add_argument('--role', choices=ROLES, help='make a certificate for this role')
    c.add_argument('--name', help='common name (default: the role); the ACL knows it')
    c.add_argument('--host', action='append', default=[],
                   help='address or DNS name the holder is reached at (repeatable; default '
                        'localhost and 127.0.0.1)')
    c.add_argument('--ca-dir', help='where ca.pem and ca.key are (default: --out)')
    c.add_argument('--days', type=int, help='validity (CA 3650, role 365)')
    r = verbs.add_parser('router', help='host a Zenoh router')
    r.add_argument('--config', required=True, help='Zenoh JSON5 file (mode: "router")')
    r.add_argument('--duration', type=float, default=0.0, help='stop after S seconds (0: run '
                   'until Ctrl-C)')
    s = verbs.add_parser('status', help='the running link\'s state')
    s.add_argument('--timeout', type=float, default=5.0)
    p.set_defaults(run=run)


def run(args) -> int:
    from ..link.certs import CertError
    from ..link.zconfig import LinkConfigError
    try:
        return {'certs': certs, 'router': router, 'status': status}[args.verb](args)
    except (CertError, LinkConfigError, LinkCmdError) as err:
        sys.stderr.write(f'exo-teleop link {args.verb}: error: {err}\n')
        return 2


def certs(args) -> int:
    from ..link import certs as c
    out = Path(args.out)
    if args.ca == bool(args.role):
        raise LinkCmdError('give either --ca or --role ROLE')
    if args.ca:
        cert, key = c.make_ca(out, **({'days': args.days} if args.days else {}))
    else:
        ca_dir = Path(args.ca_dir or args.out)
        cert, key = c.make_role(ca_dir, out, args.role, args.name, args.host or None,
                                **({'days': args.days} if args.days else {}))
    print(f'{cert}\n{key} (0600)')
    return 0


def router(args) -> int:
    """Open a router session from the file and keep it open."""
    import zenoh

    from ..link.zconfig import load_link
    settings = load_link(args.config, name='router', side=None)
    if settings.insecure:
        print(f'WARN: {args.config}: metadata insecure: true: plaintext endpoints allowed; '
              'for tests only', file=sys.stderr)
    try:
        session = zenoh.open(settings.config)
    except Exception as err:  # noqa: BLE001 - ZError: a port taken, a file zenoh refuses
        raise LinkCmdError(f'{args.config}: the router did not start: '
                           f'{str(err).strip().splitlines()[0]}') from None
    acl = 'access control on' if _acl_enabled(settings.config) else \
        'NO access control: any certified client may publish anything'
    print(f'router {session.zid()} listening on {", ".join(settings.endpoints)} ({acl})',
          flush=True)
    end = time.monotonic() + args.duration if args.duration > 0 else float('inf')
    try:
        while time.monotonic() < end:
            time.sleep(0.2)
    except KeyboardInterrupt:
        pass
    finally:
        session.close()
    return 0


def _acl_enabled(config) -> bool:
    import json
    try:
        return bool(json.loads(config.get_json('access_control/enabled')))
    except Exception:  # noqa: BLE001 - absent
        return False


def status(args) -> int:
    from .link_lines import describe
    from .operator import OperatorError
    from .operator_dds import open_session
    try:
        session = open_session(args.timeout)
        try:
            seen = session.diagnostics(args.timeout)
        finally:
            session.close()
    except OperatorError as err:
        raise LinkCmdError(str(err)) from None
    st = seen.get('teleop_bridge: link')
    if st is None:
        raise LinkCmdError('no teleop_bridge on /diagnostics (is a teleoperation session '
                           'running, on this ROS_DOMAIN_ID?)')
    print('\n'.join(describe(st.message, st.values)))
    return 0
