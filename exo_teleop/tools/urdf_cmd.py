"""`exo-teleop urdf`: write config/exo.urdf from config/exo_tables.yaml."""

import sys
from pathlib import Path

from ..core.tables import load_tables
from ..core.urdf import generate_urdf
from ..paths import config_path


def add_parser(sub, name: str) -> None:
    """Register the subcommand."""
    p = sub.add_parser(name, help='generate the URDF from the D-H and inertia tables')
    p.add_argument('--tables', help='tables YAML (default: config/exo_tables.yaml)')
    p.add_argument('--out', help="output file, '-' for stdout (default: config/exo.urdf)")
    p.set_defaults(run=run)


def run(args) -> int:
    """Generate and write the URDF."""
    text = generate_urdf(load_tables(args.tables))
    if args.out == '-':
        sys.stdout.write(text)
        return 0
    out = Path(args.out) if args.out else config_path('exo.urdf')
    out.write_text(text)
    print(f'wrote {out}')
    return 0
