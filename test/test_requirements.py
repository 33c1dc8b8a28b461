"""requirements.lock pins what requirements.txt pins (make lock regenerates it)."""

import re
import subprocess
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]


def pins(path: Path) -> dict:
    """Normalized name (PEP 503) -> version of every `name[extras]==version` line."""
    out = {}
    for line in path.read_text().splitlines():
        line = line.split('#', 1)[0].strip()
        if not line:
            continue
        match = re.fullmatch(r'([A-Za-z0-9._-]+)(\[[^\]]*\])?==(\S+)'
                             r'( --hash=sha256:[0-9a-f]{64})?', line)
        assert match, f'{path.name}: not a pin: {line!r}'
        out[re.sub(r'[-_.]+', '-', match[1]).lower()] = match[3]
    return out


def test_the_lock_pins_every_requirement_at_its_version():
    wanted, locked = pins(REPO / 'requirements.txt'), pins(REPO / 'requirements.lock')
    differ = {name: (version, locked.get(name)) for name, version in wanted.items()
              if locked.get(name) != version}
    assert not differ, f'requirements.lock is stale (make lock): {differ}'
    assert len(locked) > len(wanted)  # and their dependencies


def test_the_lock_names_the_interpreter_it_was_made_for():
    first = (REPO / 'requirements.lock').read_text().splitlines()[0]
    assert re.fullmatch(r'# python 3\.\d+ \S+', first), first


def test_every_locked_distribution_has_its_hash_and_where_it_was_found():
    lines = [line for line in (REPO / 'requirements.lock').read_text().splitlines()
             if not line.startswith('#')]
    for line in lines:
        assert re.fullmatch(r'\S+==\S+ --hash=sha256:[0-9a-f]{64}  # (https|file)://\S+\.(whl|tar\.gz)',
                            line), line


def direct(line: str) -> str:
    """scripts/install_venv.sh's `direct` on one lock line."""
    script = (REPO / 'scripts' / 'install_venv.sh').read_text()
    body = script[script.index('direct() {'):]
    body = body[:body.index('\n}\n') + 3]
    return subprocess.run(['bash', '-c', f'{body}\ndirect "$1"', 'direct', line],
                          capture_output=True, text=True, check=True).stdout.strip()


def test_the_installer_takes_a_wheel_from_its_url_only_where_it_is_reachable(tmp_path):
    wheel = tmp_path / 'foo-1.0-py3-none-any.whl'
    wheel.write_bytes(b'')
    pin = 'foo==1.0 --hash=sha256:' + 'a' * 64
    assert direct(f'{pin}  # file://{wheel}') == f'foo @ file://{wheel} --hash=sha256:' + 'a' * 64
    assert direct(f'{pin}  # https://files.example/foo.whl') == \
        'foo @ https://files.example/foo.whl --hash=sha256:' + 'a' * 64
    # a mirror this machine does not have: by name and hash from the index
    assert direct(f'{pin}  # file://{tmp_path}/gone.whl') == pin
