"""Parameter specifications, validation and ROS params-YAML loading (pure Python).

Every model, control law and node describes its parameters with :class:`Param`.
The same list drives

* validation in batch mode (:func:`validate`), which raises :class:`ParameterError`
  with a one-line message naming the parameter and the allowed values;
* ``declare_parameter`` with descriptors (units, ranges) in the ROS nodes;
* the README's parameter tables.

Params files use the ROS 2 layout::

    /**/continuum_plant:        # node name in any namespace, or /** for every node
      ros__parameters:
        mass: [0.2, 0.15, 0.15, 0.1]

Nested dictionaries below ``ros__parameters`` are flattened with dots, as ROS does.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Iterable, Mapping, Sequence

TYPES = ('float', 'int', 'bool', 'str', 'float_array', 'int_array', 'str_array')


class ParameterError(ValueError):
    """A parameter value outside its allowed set. ``str(err)`` is one line."""

    def __init__(self, name: str, message: str):
        self.name = name
        self.detail = message
        # a command-line flag ('--out') or positional ('SCENARIO') is named as argparse names it
        super().__init__(f'argument {name}: {message}' if name.startswith('--') or name.isupper()
                         else f"parameter '{name}': {message}")

    def prefixed(self, prefix: str, names=None) -> 'ParameterError':
        """The same error under the node's dotted name (``radius`` -> ``reference.radius``) when
        it names one of ``names`` (all when None); else itself."""
        if names is not None and self.name not in names:
            return self
        return ParameterError(prefix + self.name, self.detail)


@dataclass(frozen=True)
class Param:
    """One parameter.

    ``length`` fixes the length of an array parameter: an int, the name of another
    (int) parameter, or a callable taking the validated dict so far.
    ``min``/``max`` bound scalars and every element of numeric arrays;
    ``exclusive_min`` makes ``min`` strict (``> min``).
    """

    name: str
    default: Any
    description: str = ''
    units: str = ''
    type: str = 'float'
    min: float | None = None
    max: float | None = None
    exclusive_min: bool = False
    choices: tuple | None = None
    length: int | str | Callable[[dict], int] | None = None
    read_only: bool = False

    def __post_init__(self):
        if self.type not in TYPES:
            raise ValueError(f'Param {self.name}: unknown type {self.type!r}')

    # -- text helpers -------------------------------------------------------------
    def allowed(self) -> str:
        """Human text of the allowed values, used in error messages and docs."""
        if self.choices is not None:
            return 'one of ' + ', '.join(repr(c) for c in self.choices)
        lo = None if self.min is None else (('> ' if self.exclusive_min else '>= ') + f'{self.min:g}')
        hi = None if self.max is None else f'<= {self.max:g}'
        rng = ' and '.join(x for x in (lo, hi) if x)
        base = {'float': 'a number', 'int': 'an integer', 'bool': 'true or false',
                'str': 'a string', 'float_array': 'a list of numbers',
                'int_array': 'a list of integers', 'str_array': 'a list of strings'}[self.type]
        return base + (f' {rng}' if rng else '')


def _is_number(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def _coerce_scalar(p: Param, v, elem_type: str):
    if elem_type == 'float':
        if not _is_number(v) and not _is_numpy_number(v):
            raise ParameterError(p.name, f'must be {p.allowed()} (got {v!r})')
        v = float(v)
        if not math.isfinite(v):
            raise ParameterError(p.name, f'must be finite, {p.allowed()} (got {v!r})')
    elif elem_type == 'int':
        if isinstance(v, bool) or not (isinstance(v, int) or _is_numpy_int(v)
                                       or (isinstance(v, float) and v.is_integer())):
            raise ParameterError(p.name, f'must be {p.allowed()} (got {v!r})')
        v = int(v)
    elif elem_type == 'bool':
        if not isinstance(v, bool):
            raise ParameterError(p.name, f'must be true or false (got {v!r})')
    elif elem_type == 'str':
        if not isinstance(v, str):
            raise ParameterError(p.name, f'must be {p.allowed()} (got {v!r})')
    if elem_type in ('float', 'int'):
        if p.min is not None and (v <= p.min if p.exclusive_min else v < p.min):
            raise ParameterError(p.name, f'must be {p.allowed()} (got {v!r})')
        if p.max is not None and v > p.max:
            raise ParameterError(p.name, f'must be {p.allowed()} (got {v!r})')
    if p.choices is not None and v not in p.choices:
        raise ParameterError(p.name, f'must be {p.allowed()} (got {v!r})')
    return v


def _is_numpy_number(v) -> bool:
    try:
        import numpy as np
        return isinstance(v, (np.floating, np.integer))
    except ImportError:  # pragma: no cover
        return False


def _is_numpy_int(v) -> bool:
    try:
        import numpy as np
        return isinstance(v, np.integer)
    except ImportError:  # pragma: no cover
        return False


def coerce(p: Param, v, values: Mapping[str, Any]):
    """Check and convert one value; ``values`` holds the parameters validated so far."""
    if p.type.endswith('_array'):
        elem = p.type[:-6]
        if hasattr(v, 'tolist'):
            v = v.tolist()
        if _is_number(v) and elem in ('float', 'int'):
            v = [v]
        if not isinstance(v, (list, tuple)):
            raise ParameterError(p.name, f'must be {p.allowed()} (got {v!r})')
        out = [_coerce_scalar(p, x, elem) for x in v]
        n = p.length
        if callable(n):
            n = n(dict(values))
        elif isinstance(n, str):
            n = values[n]
        if n is not None and len(out) != n:
            src = f" (= {p.length})" if isinstance(p.length, str) else ''
            raise ParameterError(p.name, f'must have {n} elements{src}, got {len(out)}')
        return out
    return _coerce_scalar(p, v, p.type)


def validate(specs: Sequence[Param], values: Mapping[str, Any] | None = None,
             *, allow_unknown: bool = False, where: str = '') -> dict:
    """Fill defaults, coerce types and check ranges. Raises ParameterError.

    Parameters are validated in the order of ``specs`` so that a ``length`` can refer
    to an earlier parameter.
    """
    values = dict(values or {})
    names = [p.name for p in specs]
    if not allow_unknown:
        unknown = sorted(set(values) - set(names))
        if unknown:
            raise unknown_parameter(unknown[0], names, where)
    out: dict = {}
    for p in specs:
        v = values.get(p.name, p.default)
        out[p.name] = coerce(p, v, out)
    return out


def unknown_parameter(name: str, known: Sequence[str], where: str = '') -> ParameterError:
    """The one-line error for a parameter nobody declared, naming the closest valid name."""
    import difflib
    close = difflib.get_close_matches(name, list(known), n=1, cutoff=0.6)
    hint = f"did you mean '{close[0]}'?" if close else f'known: {", ".join(sorted(known))}'
    return ParameterError(name, f'unknown parameter{" for " + where if where else ""}; {hint}')


CONFIG_MAX_BYTES = 16 << 20            # a scenario / params / study file read at most


def read_config_bytes(path: Path) -> bytes:
    """A config file's bytes: a regular file (a FIFO would block), at most 16 MiB."""
    import stat
    st = path.stat()
    if not stat.S_ISREG(st.st_mode):
        raise IsADirectoryError(f'{path} is not a regular file')
    if st.st_size > CONFIG_MAX_BYTES:
        raise OSError(f'{path}: {st.st_size} bytes, more than a config file of {CONFIG_MAX_BYTES >> 20} MiB')
    return path.read_bytes()


def flatten(d: Mapping, prefix: str = '') -> dict:
    out = {}
    for k, v in d.items():
        key = f'{prefix}{k}'
        if isinstance(v, Mapping):
            out.update(flatten(v, key + '.'))
        else:
            out[key] = v
    return out


def _yaml_load(text, what: str = 'params file'):
    """Bounded YAML (core/yamlsafe.py: depth, values, alias expansion) read as rcl reads a
    params file: ``!!python/tuple`` as a list (launch_ros writes the list values of a node's
    ``parameters`` dict so) and ``1e1`` as a double (strtod), which YAML 1.1 leaves a string."""
    from .yamlsafe import CONFIG_DEPTH, CONFIG_NODES, load
    return load(text, what, max_depth=CONFIG_DEPTH, max_nodes=CONFIG_NODES, tuples=True)


def load_params_yaml(path: str | Path, node_name: str | None = None) -> dict:
    """Read a ROS 2 params file; return the flattened ``ros__parameters`` for a node.

    Entries under ``/**`` apply to every node; a node's own entry overrides them.
    With ``node_name=None`` every section is merged (in file order).
    """
    from .yamlsafe import YamlLimitError

    path = Path(path)
    try:
        data = _yaml_load(read_config_bytes(path), str(path)) or {}
    except FileNotFoundError:
        raise ParameterError('params_file', f'file not found: {path}') from None
    except (IsADirectoryError, PermissionError, UnicodeDecodeError, OSError) as exc:
        raise ParameterError('params_file', f'{path}: cannot be read as a YAML text file ({type(exc).__name__})') from None
    except YamlLimitError as exc:
        raise ParameterError('params_file', str(exc)) from None
    if not isinstance(data, Mapping):
        raise ParameterError('params_file', f'{path}: expected a mapping of node names')
    out: dict = {}
    for key, section in data.items():
        if not isinstance(section, Mapping) or 'ros__parameters' not in section:
            raise ParameterError('params_file', f'{path}: section {key!r} has no ros__parameters')
        if not isinstance(section['ros__parameters'], (Mapping, type(None))):
            raise ParameterError('params_file', f'{path}: {key}.ros__parameters must be a mapping of parameter '
                                 f"names to values (got {type(section['ros__parameters']).__name__})")
        # keys: 'node', '/ns/node', '/**/node' (any namespace) or '/**' (every node)
        name = str(key).strip('/').split('/')[-1]
        if node_name is None or name in ('**', node_name):
            out.update(flatten(section['ros__parameters'] or {}))
    return out


def merge_params(*dicts: Mapping | None) -> dict:
    out: dict = {}
    for d in dicts:
        if d:
            out.update(flatten(d))
    return out


def markdown_table(specs: Iterable[Param]) -> str:
    """A Markdown table of parameters (for the README and docs)."""
    rows = ['| parameter | default | units | allowed | description |', '|---|---|---|---|---|']
    for p in specs:
        rows.append(f'| `{p.name}` | `{p.default}` | {p.units} | {p.allowed()} | {p.description} |')
    return '\n'.join(rows)

