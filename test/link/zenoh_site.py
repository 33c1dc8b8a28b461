"""A deployment on 127.0.0.1 for the in-process link tests: a CA, role certificates, a
router on a free port, and ZenohLink ends; plus the intruders' files."""

import socket
import time

from exo_teleop.link import certs, deploy
from exo_teleop.link.zconfig import load_link
from exo_teleop.link.zenoh_link import ZenohLink


def free_port() -> int:
    with socket.socket() as s:
        s.bind(('127.0.0.1', 0))
        return s.getsockname()[1]


def make_site(d, acl: bool = True, viewer_sees_subscribers: bool = False):
    """The deployment's files in d (router on a free port); the intruders' certificates:
    viewer (this CA, CN=viewer), rogue/follower (another CA, CN=follower), and a client
    configuration without any certificate."""
    port = free_port()
    endpoint = f'tls/127.0.0.1:{port}'
    deploy.make_deployment(d, [endpoint], ['127.0.0.1', 'localhost'],
                           names=('router', 'leader', 'follower', 'viewer'))
    if not acl:
        deploy.write_config('router', d / 'router.json5', [endpoint], acl=False)
    if viewer_sees_subscribers:  # its puts then reach the router: the ingress rule decides
        text = (d / 'router.json5').read_text().replace(
            '    subjects: [',
            '    subjects: [\n      { id: "viewer", cert_common_names: ["viewer"] },')
        text = text.replace('    policies: [', '    policies: [\n      { subjects: ["viewer"], '
                            'rules: ["follower_matches", "leader_matches"] },')
        (d / 'router.json5').write_text(text)
    write_intruders(d, 'follower')
    return d


def make_direct_site(d, acl: bool = True):
    """A direct deployment in d (the follower listens on a free port, with the list; the
    leader connects); the intruders' files are the leader's with another certificate:
    viewer (this CA, CN=viewer), rogue/leader (another CA, CN=leader), and none at all."""
    endpoint = f'tls/127.0.0.1:{free_port()}'
    deploy.make_direct_deployment(d, endpoint, ['127.0.0.1', 'localhost'],
                                  names=('leader', 'follower', 'viewer'), acl=acl)
    write_intruders(d, 'leader')
    return d


def write_intruders(d, posing_as: str) -> None:
    """The intruders' files, each the `posing_as` end's file with another certificate:
    viewer.json5 (this CA, CN=viewer), rogue.json5 (another CA, CN=posing_as) and
    nocert.json5 (none)."""
    certs.make_ca(d / 'rogue')
    certs.make_role(d / 'rogue', d / 'rogue', posing_as, hosts=['127.0.0.1'])
    text = (d / f'{posing_as}.json5').read_text()
    (d / 'viewer.json5').write_text(text.replace(f'certs/{posing_as}.', 'certs/viewer.'))
    (d / 'rogue.json5').write_text(text.replace(f'"certs/{posing_as}.',
                                                f'"rogue/{posing_as}.'))
    lines = [line for line in text.splitlines() if 'connect_certificate' not in line
             and 'connect_private_key' not in line]
    (d / 'nocert.json5').write_text('\n'.join(lines))


def open_router(d):
    import zenoh
    return zenoh.open(load_link(d / 'router.json5', 'router', None).config)


class End:
    """A ZenohLink end that records what it delivers: [(ros name, bytes)]. Polled (no
    callback): `pump()` takes what waits, as the owner's loop would."""

    def __init__(self, d, side: str, require_signature: bool = True, polled: bool = False,
                 receive=None):
        self.got = []
        peer = 'follower' if side == 'leader' else 'leader'
        on_data = None if polled else lambda name, data: self.got.append((name, data))
        self.link = ZenohLink(load_link(d / f'{side}.json5', side, side), side, peer,
                              require_signature, on_data, log=lambda line: None,
                              receive=receive)
        self.polled = polled
        self.link.start()

    def pump(self) -> None:
        if self.polled:
            self.got += self.link.poll()

    def wait_up(self, timeout_s: float = 15.0) -> bool:
        end = time.monotonic() + timeout_s
        while time.monotonic() < end:
            self.pump()
            if self.link.status()['state'] == 'up':
                return True
            time.sleep(0.05)
        return False

    def close(self):
        self.link.close()
