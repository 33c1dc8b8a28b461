"""Rooms with one purpose each: no module of the package is over MAX_LINES lines (a module
that grows past it has taken on a second job; split it along its seam)."""


from repo_paths import REPO

MAX_LINES = 400


def test_no_module_of_the_package_is_over_400_lines():
    sizes = {str(path.relative_to(REPO)): len(path.read_text().splitlines())
             for path in (REPO / 'exo_teleop').rglob('*.py')}
    assert len(sizes) > 50  # the package was found
    over = {name: n for name, n in sizes.items() if n > MAX_LINES}
    assert not over, over
