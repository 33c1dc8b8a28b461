"""`exo-teleop`: the project's command line (subcommands model, urdf, sim, ...)."""

import argparse
import importlib
import sys

# subcommand -> its module in this package (each has add_parser(subparsers, name)); only the
# one on the command line is imported (`exo-teleop ctl` does not pay for pinocchio, mcap and
# the node classes: 1.2 -> 0.4 s of imports here, more beside a running session)
SUBCOMMANDS = {
    'model': 'model_cmd',
    'urdf': 'urdf_cmd',
    'sim': 'sim_cmd',
    'bringup': 'bringup',
    'record': 'record_cmd',
    'play': 'play_cmd',
    'report': 'report_cmd',
    'experiment': 'experiment_cmd',
    'ctl': 'ctl_cmd',
    'view': 'view_cmd',
    'link': 'link_cmd',
    'rig': 'rig_cmd',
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


def build_parser(command: str | None = None) -> argparse.ArgumentParser:
    """The top-level parser with one subparser per subcommand; given `command`, only that one
    is built in full (the others are names, for the error of a misspelt one)."""
    parser = OneLineErrorParser(
        prog='exo-teleop',
        description='Haptic exoskeleton teleoperation: model, simulation, bringup, recording.')
    sub = parser.add_subparsers(dest='command', required=True, parser_class=OneLineErrorParser)
    for name, module_name in SUBCOMMANDS.items():
        if command in (None, name):
            importlib.import_module(f'.{module_name}', __package__).add_parser(sub, name)
        else:
            sub.add_parser(name)
    return parser


def chosen_command(argv: list[str]) -> str | None:
    """The subcommand when it is the first argument (`exo-teleop ctl ...`), else None (help,
    an option first, a misspelt name: the full parser answers)."""
    return argv[0] if argv and argv[0] in SUBCOMMANDS else None


def main(argv: list[str] | None = None) -> int:
    """Entry point of the `exo-teleop` console script."""
    argv = list(sys.argv[1:] if argv is None else argv)
    parser = build_parser(chosen_command(argv))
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
