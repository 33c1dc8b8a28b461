"""The checked-in URDF is what the generator makes from the tables."""

from repo_paths import REPO

from exo_teleop.core.tables import load_tables
from exo_teleop.core.urdf import generate_urdf


def test_checked_in_urdf_matches_generator():
    checked_in = (REPO / 'config' / 'exo.urdf').read_text()
    assert checked_in == generate_urdf(load_tables()), 'run `make urdf` and commit the result'


def test_tables_yaml_matches_the_paper():
    import numpy as np
    import reference_model as ref
    t = load_tables()
    np.testing.assert_allclose(t.mass_kg, ref.MASS)
    np.testing.assert_allclose(t.com_m, ref.COM)
    np.testing.assert_allclose(t.inertia_kgm2, ref.INERTIA)
    np.testing.assert_allclose(t.a_m, ref.A)
    np.testing.assert_allclose(t.d_m, ref.D)
