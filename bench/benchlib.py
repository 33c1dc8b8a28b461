"""What every benchmark writes: bench/results/<bench>.json with the date, the commit and
the host it ran on, so that a figure in the docs names where it came from."""

import datetime
import json
import os
import platform
import subprocess
from pathlib import Path

RESULTS = Path(__file__).resolve().parent / 'results'


def host() -> dict:
    """CPU model, cores, kernel, Python, and this process's scheduling."""
    model = ''
    try:
        for line in Path('/proc/cpuinfo').read_text().splitlines():
            if line.startswith('model name'):
                model = line.split(':', 1)[1].strip()
                break
    except OSError:
        pass
    return {'cpu': model or platform.processor(), 'cores': os.cpu_count(),
            'kernel': platform.release(), 'python': platform.python_version(),
            'machine': platform.machine()}


def commit() -> str:
    """The short commit id, '-dirty' when a tracked file differs from it (the index is
    refreshed first: `git describe --dirty` alone calls a file that was only touched dirty)."""
    def git(*args) -> str:
        return subprocess.run(['git', *args], capture_output=True, text=True,
                              cwd=RESULTS.parent, check=True).stdout.strip()
    try:
        head = git('rev-parse', '--short', 'HEAD')
        dirty = git('status', '--porcelain', '--untracked-files=no')
    except (OSError, subprocess.CalledProcessError):
        return 'unknown'
    return head + ('-dirty' if dirty else '')


def write(bench: str, result: dict) -> Path:
    """bench/results/<bench>.json: {bench, date, commit, host, **result}."""
    RESULTS.mkdir(parents=True, exist_ok=True)
    path = RESULTS / f'{bench}.json'
    record = {'bench': bench,
              'date': datetime.datetime.now(datetime.timezone.utc).isoformat(timespec='seconds'),
              'commit': commit(), 'host': host(), **result}
    path.write_text(json.dumps(record, indent=2) + '\n')
    return path
