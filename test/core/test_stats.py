"""The one percentile helper (core/stats.py), against values computed by hand, and the check
that it is the only one in the package."""

import math
import re

from repo_paths import REPO

from exo_teleop.core.stats import percentiles


def test_percentiles_of_one_to_a_hundred():
    # ranks 0..99 over 1..100: p50 at rank 49.5 -> 50.5; p99 at rank 98.01 -> 99.01
    got = percentiles(range(1, 101), scale=2.0)
    assert math.isclose(got['p50'], 2 * 50.5) and math.isclose(got['p99'], 2 * 99.01), got
    assert got['max'] == 200.0, got


def test_no_samples_give_nan():
    assert all(math.isnan(v) for v in percentiles([]).values())


def test_it_is_the_only_percentile_helper_in_the_package():
    others = []
    for path in (REPO / 'exo_teleop').rglob('*.py'):
        if path.name == 'stats.py' and path.parent.name == 'core':
            continue
        text = path.read_text()
        if re.search(r'np\.percentile\(|def \w*percentile', text):
            others.append(str(path.relative_to(REPO)))
    assert others == [], others
