"""Message definitions the way rosbag2's MCAP plugin stores them (schema encoding ``ros2msg``).

``full_text('sensor_msgs/msg/JointState')`` returns the .msg text of the type followed by
each dependency, depth first, in sorted order per level, each preceded by a line of 80
``=`` and ``MSG: <pkg>/<Type>`` (the dependency name as written in the .msg), exactly the
concatenation rosbag2_storage_mcap's MessageDefinitionCache builds.  The .msg files are
found under ``<prefix>/share/<pkg>/msg`` for each prefix in AMENT_PREFIX_PATH and the
interpreter prefix (the venv).  ``type_hash(type)`` reads the RIHS01 hash from the
``.json`` type description installed beside the .msg (rosidl generates it).
"""
from __future__ import annotations

import functools
import json
import os
import re
import sys
from pathlib import Path

DELIM = '=' * 80 + '\n'
_PKG_TYPE = re.compile(r'^([a-zA-Z][a-zA-Z0-9_]*)/((?:msg|srv)/)?([a-zA-Z][a-zA-Z0-9_]*)$')
_FIELD_TYPE = re.compile(r'(?:^|\n)\s*([a-zA-Z0-9_/]+)(?:\[[^\]]*\])?\s+')
PRIMITIVES = frozenset(('bool', 'byte', 'char', 'float32', 'float64', 'int8', 'uint8', 'int16',
                        'uint16', 'int32', 'uint32', 'int64', 'uint64', 'string'))


class DefinitionNotFound(LookupError):
    pass


def share_dirs():
    seen = []
    for p in os.environ.get('AMENT_PREFIX_PATH', '').split(os.pathsep) + [sys.prefix]:
        if p and p not in seen:
            seen.append(p)
    return [Path(p) / 'share' for p in seen]


def split_type(name: str):
    """'pkg/msg/Type' or 'pkg/Type' -> (pkg, 'msg', Type)."""
    m = _PKG_TYPE.match(name)
    if not m:
        raise DefinitionNotFound(f'message type name {name!r} is not of the form pkg/msg/Type')
    return m.group(1), (m.group(2) or 'msg/').rstrip('/'), m.group(3)


def normalize(name: str) -> str:
    pkg, ns, t = split_type(name)
    return f'{pkg}/{ns}/{t}'


@functools.lru_cache(maxsize=None)
def _find(pkg: str, ns: str, t: str, ext: str) -> Path:
    for d in share_dirs():
        f = d / pkg / ns / f'{t}{ext}'
        if f.is_file():
            return f
    raise DefinitionNotFound(f'no {ext} definition for {pkg}/{ns}/{t} under '
                             f'{", ".join(str(d) for d in share_dirs())}')


@functools.lru_cache(maxsize=None)
def msg_text(name: str) -> str:
    pkg, ns, t = split_type(name)
    return _find(pkg, ns, t, '.msg').read_text()


@functools.lru_cache(maxsize=None)
def srv_texts(name: str) -> tuple:
    """(request, response) .msg texts of a service type ('pkg/srv/Type'), split at its '---'."""
    pkg, _, t = split_type(name)
    text = _find(pkg, 'srv', t, '.srv').read_text()
    lines = text.splitlines(keepends=True)
    cut = next((i for i, ln in enumerate(lines) if ln.strip() == '---'), None)
    if cut is None:
        raise DefinitionNotFound(f'{pkg}/srv/{t}.srv has no --- line')
    return ''.join(lines[:cut]), ''.join(lines[cut + 1:])


def dependencies(text: str, package: str):
    deps = set()
    for m in _FIELD_TYPE.finditer(text):
        t = m.group(1)
        if t in PRIMITIVES:
            continue
        deps.add(t if '/' in t else f'{package}/{t}')
    return sorted(deps)


@functools.lru_cache(maxsize=None)
def full_text(name: str) -> str:
    """rosbag2-style concatenated definition of ``name`` and all its dependencies."""
    seen = set()

    def rec(n, depth):
        if depth <= 0:
            raise DefinitionNotFound(f'max recursion depth resolving {name}')
        text = msg_text(n)
        pkg = split_type(n)[0]
        out = text
        for dep in dependencies(text, pkg):
            if dep not in seen:
                seen.add(dep)
                out += '\n' + DELIM + 'MSG: ' + dep + '\n' + rec(dep, depth - 1)
        return out

    return rec(name, 50)


@functools.lru_cache(maxsize=None)
def type_hash(name: str) -> str:
    """RIHS01 type description hash ('' when no .json description is installed)."""
    try:
        pkg, ns, t = split_type(name)
        data = json.loads(_find(pkg, ns, t, '.json').read_text())
    except (DefinitionNotFound, ValueError, OSError):
        return ''
    full = f'{pkg}/{ns}/{t}'
    for h in data.get('type_hashes', []):
        if h.get('type_name') == full:
            return h.get('hash_string', '')
    return ''
