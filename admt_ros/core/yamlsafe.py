"""Bounded YAML loading for every file a user (or a bag) hands us.

``yaml.safe_load`` is safe from code execution but not from size: an anchor bomb (a 1.4 KB
file of aliases to aliases) loads as a small shared graph that any traversal then expands
to 10^9 nodes; nesting a few thousand levels deep raises RecursionError in the composer or
constructor; a few MB of short items take a minute in the pure-Python loader. ``load``
bounds all three before anything is constructed: it walks the parse events (libyaml's
event parser is iterative, C when available), counting the nesting depth, the nodes and the
aliases, and refuses past the limits with one line; when the document holds aliases, the
size of the loaded value *as expanded* (what a traversal will visit) is bounded too.
"""
from __future__ import annotations

import re

import yaml

try:                                  # libyaml: 10-30x faster than the pure-Python loader
    from yaml import CSafeLoader as _Loader
except ImportError:                   # pragma: no cover - libyaml is in the wheels we use
    from yaml import SafeLoader as _Loader



class _RosLoader(_Loader):
    """YAML 1.1 plus the floats ROS's parameter parser (rcl_yaml_param_parser: strtod) takes
    that YAML 1.1 leaves strings: ``1e1``, ``-2E-3``, ``5.e3`` (no dot or no digits after it)."""


_RosLoader.add_implicit_resolver(
    'tag:yaml.org,2002:float',
    re.compile(r'^[-+]?(?:[0-9]+\.?[0-9]*|\.[0-9]+)[eE][-+]?[0-9]+$'), list('-+0123456789.'))



class _RosTupleLoader(_RosLoader):
    """Also ``!!python/tuple`` (read as a list): launch_ros writes list parameters so."""


_RosTupleLoader.add_constructor('tag:yaml.org,2002:python/tuple',
                                lambda ld, node: ld.construct_sequence(node))

MAX_DEPTH = 100
MAX_NODES = 1_000_000
CONFIG_DEPTH = 32                     # scenario, params and study files: nesting levels
CONFIG_NODES = 100_000                # and values (a 2 M-element array took 90 s to refuse)


class YamlLimitError(ValueError):
    """The document passes a bound (depth, nodes, expanded size) or does not parse;
    ``str()`` is one line."""


def _events(text):
    return yaml.parse(text, Loader=_Loader)


def load(text, what: str = 'YAML', max_depth: int = MAX_DEPTH, max_nodes: int = MAX_NODES,
         ros_floats: bool = False, tuples: bool = False):
    """``yaml.safe_load(text)`` within the bounds; YamlLimitError (one line naming ``what``)
    when it passes one or is not YAML. ``text``: str or bytes (bytes must be UTF-8).
    ``ros_floats``: read ``1e1`` as ROS's parameter parser does (a float); ``tuples``: that,
    and ``!!python/tuple`` as a list (ROS params files written by launch_ros)."""
    if isinstance(text, (bytes, bytearray)):
        try:
            text = bytes(text).decode('utf-8')
        except UnicodeDecodeError as exc:
            raise YamlLimitError(f'{what}: not UTF-8 text (byte {exc.start}: {exc.object[exc.start:exc.start + 1]!r})') \
                from None
    depth = nodes = aliases = 0
    try:
        for ev in _events(text):
            t = type(ev)
            if t is yaml.MappingStartEvent or t is yaml.SequenceStartEvent:
                depth += 1
                nodes += 1
                if depth > max_depth:
                    raise YamlLimitError(f'{what}: nests deeper than {max_depth} levels')
            elif t is yaml.MappingEndEvent or t is yaml.SequenceEndEvent:
                depth -= 1
            elif t is yaml.ScalarEvent:
                nodes += 1
            elif t is yaml.AliasEvent:
                nodes += 1
                aliases += 1
            if nodes > max_nodes:
                raise YamlLimitError(f'{what}: more than {max_nodes} values (the limit of a file we read)')
        loader = _RosTupleLoader if tuples else _RosLoader if ros_floats else _Loader
        data = yaml.load(text, Loader=loader)   # noqa: S506 - safe loaders (C or Python)
    except YamlLimitError:
        raise
    except yaml.YAMLError as exc:
        raise YamlLimitError(f'{what}: not valid YAML ({" ".join(str(exc).split())[:300]})') from None
    except RecursionError:                              # pragma: no cover - the depth bound stops it first
        raise YamlLimitError(f'{what}: nests too deep') from None
    if aliases:
        expanded_size(data, what, max_nodes)
    return data


def expanded_size(data, what: str = 'YAML', limit: int = MAX_NODES) -> int:
    """Nodes of ``data`` counted as a traversal meets them (shared values once per
    reference), iteratively; YamlLimitError past ``limit``: an alias bomb."""
    n = 0
    stack = [data]
    while stack:
        v = stack.pop()
        n += 1
        if n > limit:
            raise YamlLimitError(f'{what}: expands to more than {limit} values through its aliases '
                                 '(&anchor / *alias; an alias bomb?)')
        if isinstance(v, dict):
            stack.extend(v.keys())
            stack.extend(v.values())
        elif isinstance(v, (list, tuple)):
            stack.extend(v)
    return n


def depth_of(data, limit: int = MAX_DEPTH) -> int:
    """Nesting depth of ``data`` (iterative); stops counting past ``limit``."""
    best = 0
    stack = [(data, 0)]
    while stack:
        v, d = stack.pop()
        if d > best:
            best = d
            if best > limit:
                return best
        if isinstance(v, dict):
            stack.extend((x, d + 1) for x in v.values())
        elif isinstance(v, (list, tuple)):
            stack.extend((x, d + 1) for x in v)
    return best
