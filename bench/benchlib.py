"""What every benchmark writes: bench/results/<bench>.json with the date, the commit and
the host it ran on, so that a figure in the docs names where it came from; and the docs'
table of it, generated between two markers in the page that shows it:

    <!-- bench_teleop table: generated from bench/results/bench_teleop.json -->
    ...
    <!-- end bench_teleop table -->

A bench rewrites its block when it writes its result (`update_docs`; `python bench/benchlib.py`
rewrites them all from the result files);
test/test_bench_tables.py fails when a block and its result file disagree."""

import datetime
import json
import os
import platform
import re
import socket
import subprocess
from pathlib import Path

RESULTS = Path(__file__).resolve().parent / 'results'
DOCS = RESULTS.parent.parent / 'docs'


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


def read(bench: str) -> dict:
    return json.loads((RESULTS / f'{bench}.json').read_text())


def provenance(record: dict) -> str:
    """'bench/results/<bench>.json: commit <c>, <cores> cores <cpu>, kernel <k>' (the date is
    in the file)."""
    h = record['host']
    return (f"`bench/results/{record['bench']}.json`: commit {record['commit']}, "
            f"{h['cores']} cores {h['cpu']}, kernel {h['kernel']}")


def _block(bench: str) -> re.Pattern:
    return re.compile(rf'(<!-- {bench} table: generated from bench/results/{bench}\.json -->\n)'
                      rf'(.*?)(\n<!-- end {bench} table -->)', re.S)


def docs_blocks(bench: str) -> list[tuple[Path, str]]:
    """(page, the block's text) for every docs page (and the README) that shows the bench's
    table."""
    out = []
    for page in [DOCS.parent / 'README.md', *sorted(DOCS.glob('*.md'))]:
        if not page.exists():
            continue
        for m in _block(bench).finditer(page.read_text()):
            out.append((page, m.group(2)))
    return out


def update_docs(bench: str, table) -> list[Path]:
    """Rewrite each docs block of `bench` with table(its result file); the pages changed."""
    text_of = table(read(bench))
    changed = []
    for page, _ in docs_blocks(bench):
        old = page.read_text()
        new = _block(bench).sub(lambda m: m.group(1) + text_of + m.group(3), old)
        if new != old:
            page.write_text(new)
            changed.append(page)
    return changed


TABLED = ('bench_teleop', 'bench_loop', 'bench_faults', 'bench_sim', 'bench_devices',
          'bench_read', 'bench_record', 'bench_gaps')  # benches with a table() shown in the docs


def main() -> int:
    """`python bench/benchlib.py`: rewrite every docs block from its result file."""
    import importlib
    import sys
    sys.path.insert(0, str(RESULTS.parent))
    for bench in TABLED:
        if (RESULTS / f'{bench}.json').exists():
            for page in update_docs(bench, importlib.import_module(bench).table):
                print(f'{page}: {bench} table rewritten')
    return 0


if __name__ == '__main__':
    raise SystemExit(main())


def free_port(kind=socket.SOCK_STREAM) -> int:
    """A port of 127.0.0.1 free now (TCP, or kind)."""
    with socket.socket(socket.AF_INET, kind) as s:
        s.bind(('127.0.0.1', 0))
        return s.getsockname()[1]
