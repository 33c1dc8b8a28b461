"""`exo-teleop`: the project's command line (subcommands model, urdf, sim, ...)."""

import argparse
import sys

from . import (
    bringup,
    ctl_cmd,
    experiment_cmd,
    model_cmd,
    play_cmd,
    record_cmd,
    report_cmd,
    sim_cmd,
    urdf_cmd,
    view_cmd,
)

SUBCOMMANDS = {
    'model': model_cmd,
    'urdf': urdf_cmd,
    'sim': sim_cmd,
    'bringup': bringup,
    'record': record_cmd,
    'play': play_cmd,
    'report': report_cmd,
    'experiment': experiment_cmd,
    'ctl': ctl_cmd,
    'view': view_cmd,
}


class OneLineErrorParser(argparse.ArgumentParser):
    """ArgumentParser whose usage errors are one line on stderr and exit code 2."""

    def error(self, message):
        """Print `<prog>: error: <message>` and exit 2 (no usage block, no traceback)."""
        sys.stderr.write(f'{self.prog}: error: {message}\n')
        sys.exit(2)


def join_negative_values(argv: list[str], options: tuple[str, ...]) -> list[str]:
    """Turn `--q -0.5,0,0,0` into `--q=-0.5,0,0,0` (argparse reads `-0.5,...` as an option)."""
    out = []
    i = 0
    while i < len(argv):
        arg = argv[i]
        if arg in options and i + 1 < len(argv) and _is_negative_number(argv[i + 1]):
            out.append(f'{arg}={argv[i + 1]}')
            i += 2
            continue
        out.append(arg)
        i += 1
    return out


def _is_negative_number(token: str) -> bool:
    head = token.split(',')[0]
    if not head.startswith('-'):
        return False
    try:
        float(head)
    except ValueError:
        return False
    return True


def build_parser() -> argparse.ArgumentParser:
    """The top-level parser with one subparser per subcommand."""
    parser = OneLineErrorParser(
        prog='exo-teleop',
        description='Haptic exoskeleton teleoperation: model, simulation, bringup, recording.')
    sub = parser.add_subparsers(dest='command', required=True, parser_class=OneLineErrorParser)
    for name, module in SUBCOMMANDS.items():
        module.add_parser(sub, name)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Entry point of the `exo-teleop` console script."""
    argv = list(sys.argv[1:] if argv is None else argv)
    parser = build_parser()
    args = parser.parse_args(join_negative_values(argv, ('--q', '--qd')))
    try:
        return int(args.run(args) or 0)
    except (ValueError, FileNotFoundError) as err:
        sys.stderr.write(f'exo-teleop {args.command}: error: {err}\n')
        return 2
    except KeyboardInterrupt:
        return 130


if __name__ == '__main__':
    sys.exit(main())
