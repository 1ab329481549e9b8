"""Message definitions as rosbag2 stores them: concatenated ros2msg text and the RIHS01 hash.

The schema text follows rosbag2's local definition source, so `ros2 bag`, Foxglove,
mcap-ros2-support and rosbags all parse it: the root type's .msg file verbatim, then for
every nested type (depth first, each once, dependencies in sorted order) a line of 80 '=',
a line 'MSG: pkg/Type' and that type's .msg file verbatim.

The type hash is REP-2011's RIHS01: sha256 over the type description (without default
values) as compact JSON. The wheels ship the description and the hash in
share/<pkg>/msg/<Type>.json; we compute the hash from the description and check it
against the shipped value, so a corrupt or mismatched install is caught, not recorded.
"""
from __future__ import annotations

import copy
import hashlib
import json
import re
from dataclasses import dataclass
from functools import cache
from pathlib import Path

from ament_index_python.packages import PackageNotFoundError, get_package_share_directory

SEPARATOR = '=' * 80
TYPE_NAME = re.compile(r'^([A-Za-z][A-Za-z0-9_]*)/(?:(msg|srv|action)/)?([A-Za-z][A-Za-z0-9_]*)$')
# A field line starts with its type; array suffixes are stripped. Comment and blank lines
# never match because '#' is not in the type character class.
FIELD_TYPE = re.compile(r'(?:^|\n)\s*([A-Za-z0-9_/]+)(?:\[[^\]]*\])?\s+')
PRIMITIVES = frozenset({'bool', 'byte', 'char', 'float32', 'float64', 'int8', 'uint8', 'int16',
                        'uint16', 'int32', 'uint32', 'int64', 'uint64', 'string', 'wstring'})


class DefinitionError(LookupError):
    """A message type's definition cannot be found or is inconsistent."""


@dataclass(frozen=True)
class MessageDefinition:
    type_name: str     # 'pkg/msg/Type'
    encoding: str      # 'ros2msg'
    text: str          # concatenated definitions
    type_hash: str     # 'RIHS01_...'


def split_type_name(type_name: str) -> tuple[str, str, str]:
    """'pkg/msg/Type' or 'pkg/Type' -> (pkg, 'msg', Type)."""
    match = TYPE_NAME.match(type_name)
    if not match:
        raise DefinitionError(f'message type name {type_name!r} is not pkg/msg/Type')
    return match.group(1), match.group(2) or 'msg', match.group(3)


def _interface_file(type_name: str, suffix: str) -> Path:
    pkg, kind, name = split_type_name(type_name)
    try:
        share = Path(get_package_share_directory(pkg))
    except PackageNotFoundError:
        raise DefinitionError(f'package {pkg!r} of {type_name} is not in the ament index '
                              '(is AMENT_PREFIX_PATH set? source tools/eco_env.sh)') from None
    path = share / kind / f'{name}{suffix}'
    if not path.is_file():
        raise DefinitionError(f'no {suffix} file for {type_name} at {path}')
    return path


@cache
def _msg_text(type_name: str) -> str:
    return _interface_file(type_name, '.msg').read_text()


def _dependencies(text: str, package: str) -> list[str]:
    found: set[str] = set()
    for match in FIELD_TYPE.finditer(text):
        field_type = match.group(1)
        if field_type in PRIMITIVES:
            continue
        found.add(field_type if '/' in field_type else f'{package}/{field_type}')
    return sorted(found)


def concatenated_definition(type_name: str) -> str:
    """The full ros2msg text of `type_name` with every nested definition appended."""
    seen: set[str] = set()

    def expand(name: str, depth: int) -> str:
        if depth > 50:
            raise DefinitionError(f'definition of {type_name} nests deeper than 50 levels')
        text = _msg_text(name)
        pkg = split_type_name(name)[0]
        parts = [text]
        for dep in _dependencies(text, pkg):
            if dep in seen:
                continue
            seen.add(dep)
            parts.append(f'\n{SEPARATOR}\nMSG: {dep}\n')
            parts.append(expand(dep, depth + 1))
        return ''.join(parts)

    return expand(type_name, 0)


def rihs01(type_description_msg: dict) -> str:
    """REP-2011 RIHS01 hash of a type description (the .json files' type_description_msg)."""
    hashable = copy.deepcopy(type_description_msg)
    for desc in [hashable['type_description'], *hashable['referenced_type_descriptions']]:
        for field in desc['fields']:
            field.pop('default_value', None)
    text = json.dumps(hashable, ensure_ascii=True, allow_nan=False, indent=None,
                      separators=(', ', ': '), sort_keys=False)
    return 'RIHS01_' + hashlib.sha256(text.encode('utf-8')).hexdigest()


@cache
def type_hash(type_name: str) -> str:
    """RIHS01 hash of `type_name`, computed and checked against the installed JSON file."""
    pkg, kind, name = split_type_name(type_name)
    full_name = f'{pkg}/{kind}/{name}'
    path = _interface_file(full_name, '.json')
    try:
        doc = json.loads(path.read_text())
        computed = rihs01(doc['type_description_msg'])
        shipped = {h['type_name']: h['hash_string'] for h in doc.get('type_hashes', [])}
    except (ValueError, KeyError, TypeError) as err:
        raise DefinitionError(f'type description {path} is malformed: {err}') from None
    if full_name in shipped and shipped[full_name] != computed:
        raise DefinitionError(f'type hash of {full_name} computed from {path} is {computed}, '
                              f'but the file says {shipped[full_name]}')
    return computed


@cache
def message_definition(type_name: str) -> MessageDefinition:
    pkg, kind, name = split_type_name(type_name)
    full_name = f'{pkg}/{kind}/{name}'
    return MessageDefinition(full_name, 'ros2msg', concatenated_definition(full_name),
                             type_hash(full_name))


def message_class(type_name: str):
    """The generated Python class of 'pkg/msg/Type' (import pkg.msg, no rosidl_runtime_py)."""
    import importlib

    pkg, kind, name = split_type_name(type_name)
    try:
        module = importlib.import_module(f'{pkg}.{kind}')
        return getattr(module, name)
    except (ImportError, AttributeError):
        raise DefinitionError(f'cannot import the Python type of {type_name}') from None
