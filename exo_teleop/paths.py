"""Where the package's data files live (installed share/ or the source tree)."""

from pathlib import Path

PACKAGE = 'exo_teleop'


def share_dir() -> Path:
    """Return the directory holding `config/` (source tree first, then the ament index)."""
    source_root = Path(__file__).resolve().parents[1]
    if (source_root / 'config' / 'exo_tables.yaml').is_file():
        return source_root
    try:
        from ament_index_python.packages import get_package_share_directory
    except ImportError as err:  # pragma: no cover - only without ROS
        raise FileNotFoundError('exo_teleop config/ not found and no ament index') from err
    return Path(get_package_share_directory(PACKAGE))


def config_path(name: str) -> Path:
    """Return the path of a file in the package's `config/` directory."""
    return share_dir() / 'config' / name
