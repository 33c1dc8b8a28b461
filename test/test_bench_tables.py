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


def test_the_loop_benchs_profile_counts_self_time_per_function_and_thread():
    """bench_loop's py-spy summary on hand-written raw stacks (py-spy --threads --format raw):
    10 samples, 6 in the loop thread (4 of them in Plant.step itself, 2 in a child), 4 in the
    writer; each thread's and function's share of all 10."""
    bench_loop = importlib.import_module('bench_loop')
    raw = '\n'.join([
        'thread (11): exo-rt-loop;Thread.run (threading.py:982);Plant.step '
        '(/work/exo_teleop/core/plant.py:105) 4',
        'thread (11): exo-rt-loop;Thread.run (threading.py:982);Plant.step '
        '(/work/exo_teleop/core/plant.py:105);friction (/work/exo_teleop/core/friction.py:57) 2',
        'thread (12): recorder-writer;Thread.run (threading.py:982);flush '
        '(/work/exo_teleop/bag/process.py:89) 4', ''])
    spent = bench_loop.top_entries(raw)
    assert spent['samples'] == 10
    assert spent['threads'] == {'exo-rt-loop': 60.0, 'recorder-writer': 40.0}
    assert spent['top'] == [['Plant.step (plant.py)', 40.0], ['flush (process.py)', 40.0],
                            ['friction (friction.py)', 20.0]]
