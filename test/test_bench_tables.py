"""Each bench's table in the docs is the one its result file gives (bench/benchlib.py): a
figure in the docs cannot drift from bench/results/<bench>.json. A re-run of the bench
rewrites both."""

import importlib
import sys

import pytest
from repo_paths import REPO

sys.path.insert(0, str(REPO / 'bench'))
import benchlib  # noqa: E402

TABLED = list(benchlib.TABLED)


@pytest.mark.parametrize('bench', TABLED)
def test_the_docs_show_the_table_of_the_result_file(bench):
    table = importlib.import_module(bench).table
    blocks = benchlib.docs_blocks(bench)
    assert blocks, f'no docs page shows the {bench} table'
    expected = table(benchlib.read(bench))
    for page, text in blocks:
        assert text == expected, f'{page.name}: the {bench} table differs from ' \
            f'bench/results/{bench}.json (run the bench, or benchlib.update_docs)'


def test_a_changed_figure_is_caught(tmp_path, monkeypatch):
    """The check can fail: a block with one figure changed is not the generated table."""
    table = importlib.import_module('bench_teleop').table
    expected = table(benchlib.read('bench_teleop'))
    page = tmp_path / 'page.md'
    head = '<!-- bench_teleop table: generated from bench/results/bench_teleop.json -->'
    tail = '<!-- end bench_teleop table -->'
    tampered = expected.replace('|', '| 9', 1)
    page.write_text(f'intro\n{head}\n{tampered}\n{tail}\nrest\n')
    monkeypatch.setattr(benchlib, 'DOCS', tmp_path)
    assert benchlib.docs_blocks('bench_teleop') == [(page, tampered)]
    assert benchlib.update_docs('bench_teleop', table) == [page]
    assert page.read_text() == f'intro\n{head}\n{expected}\n{tail}\nrest\n'
