"""requirements.lock pins what requirements.txt pins (make lock regenerates it)."""

import re
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]


def pins(path: Path) -> dict:
    """Normalized name (PEP 503) -> version of every `name[extras]==version` line."""
    out = {}
    for line in path.read_text().splitlines():
        line = line.split('#', 1)[0].strip()
        if not line:
            continue
        match = re.fullmatch(r'([A-Za-z0-9._-]+)(\[[^\]]*\])?==(\S+)', line)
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
