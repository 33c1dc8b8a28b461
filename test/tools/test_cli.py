"""The `exo-teleop` command line: one subcommand's module imported, the same parsers."""

import subprocess
import sys

import pytest

from exo_teleop.tools import cli


def imported_after(code: str) -> set:
    """The modules a fresh interpreter holds after running `code`."""
    out = subprocess.run([sys.executable, '-c', f'import sys\n{code}\n'
                          'print(" ".join(sorted(sys.modules)))'],
                         capture_output=True, text=True, timeout=120, check=True)
    return set(out.stdout.split())


def test_ctl_imports_neither_pinocchio_nor_the_nodes_nor_mcap():
    mods = imported_after('from exo_teleop.tools import cli\ncli.build_parser("ctl")')
    assert 'exo_teleop.tools.ctl_cmd' in mods
    assert not {'pinocchio', 'mcap', 'exo_teleop.tools.bringup',
                'exo_teleop.nodes.mock_hardware'} & mods


@pytest.mark.parametrize('command', sorted(cli.SUBCOMMANDS))
def test_each_subcommand_parses_alone_as_in_the_full_parser(command):
    """The subparser built alone has the same options as in the parser of every command."""
    def options(parser):
        sub = next(a for a in parser._actions if a.dest == 'command').choices[command]
        return sorted(o for a in sub._actions for o in a.option_strings)
    alone, full = options(cli.build_parser(command)), options(cli.build_parser())
    assert alone == full and '-h' in alone


def test_a_misspelt_subcommand_names_every_choice(capsys):
    with pytest.raises(SystemExit) as exit_info:
        cli.main(['bringu'])
    assert exit_info.value.code == 2
    err = capsys.readouterr().err
    assert "invalid choice: 'bringu'" in err and all(f"'{c}'" in err for c in cli.SUBCOMMANDS)
    assert cli.chosen_command(['--help']) is None and cli.chosen_command(['ctl']) == 'ctl'
