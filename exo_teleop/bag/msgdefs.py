"""`ros2msg` schema text of a message type, as rosbag2 writes it (with its dependencies).

Root .msg text as-is, then for each dependency (depth-first, sorted within a type, each once):
"\n" + 80 "=" + "\nMSG: <name as written in the referencing field>\n" + its text.
An unqualified field type gets the owning package: `Type` in sensor_msgs -> `sensor_msgs/Type`.
"""

from pathlib import Path

PRIMITIVES = {'bool', 'byte', 'char', 'float32', 'float64', 'int8', 'uint8', 'int16', 'uint16',
              'int32', 'uint32', 'int64', 'uint64', 'string', 'wstring'}
SEPARATOR = '=' * 80


class DefinitionNotFoundError(LookupError):
    """No installed .msg file for a type."""


def split_type(type_name: str) -> tuple[str, str]:
    """`pkg/msg/Type` or `pkg/Type` -> (pkg, Type)."""
    parts = type_name.split('/')
    if len(parts) == 3 and parts[1] == 'msg':
        return parts[0], parts[2]
    if len(parts) == 2:
        return parts[0], parts[1]
    raise ValueError(f'message type must be pkg/msg/Type, got {type_name!r}')


def msg_path(package: str, name: str) -> Path:
    """The installed .msg file (ament index share/<pkg>/msg/<Type>.msg)."""
    from ament_index_python.packages import PackageNotFoundError, get_package_share_directory
    try:
        share = Path(get_package_share_directory(package))
    except PackageNotFoundError as err:
        raise DefinitionNotFoundError(f'package {package!r} not installed') from err
    path = share / 'msg' / f'{name}.msg'
    if not path.is_file():
        raise DefinitionNotFoundError(f'{path} not found')
    return path


def field_types(text: str, package: str) -> list[tuple[str, str]]:
    """(name as written, resolved pkg/Type) of every non-primitive field of a .msg text."""
    out = []
    for line in text.splitlines():
        line = line.split('#', 1)[0].strip()
        if not line:
            continue
        tokens = line.split()
        if len(tokens) > 1 and ('=' in tokens[1] or (len(tokens) > 2 and tokens[2][0] == '=')):
            continue  # a constant: TYPE NAME=VALUE
        base = tokens[0].split('[', 1)[0].split('<=', 1)[0]
        if base in PRIMITIVES:
            continue
        written = base if '/' in base else f'{package}/{base}'
        out.append((written, written))
    return out


def schema_text(type_name: str) -> str:
    """The full ros2msg schema data for `type_name` (pkg/msg/Type)."""
    package, name = split_type(type_name)
    root = msg_path(package, name).read_text()
    parts = [root]
    seen: set[str] = set()

    def visit(text: str, owner: str) -> None:
        for written in sorted({w for w, _ in field_types(text, owner)}):
            if written in seen:
                continue
            seen.add(written)
            dep_pkg, dep_name = split_type(written)
            dep_text = msg_path(dep_pkg, dep_name).read_text()
            parts.append(f'\n{SEPARATOR}\nMSG: {written}\n{dep_text}')
            visit(dep_text, dep_pkg)

    visit(root, package)
    return ''.join(parts)


def has_header(type_name: str) -> bool:
    """True if the type's first field is a std_msgs/Header (publish time = its stamp)."""
    package, name = split_type(type_name)
    for line in msg_path(package, name).read_text().splitlines():
        line = line.split('#', 1)[0].strip()
        if line:
            return line.split()[0] in ('std_msgs/Header', 'Header')
    return False
