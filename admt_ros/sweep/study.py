"""Study files: what to run (a scenario or a batch function), over which grid, which metrics.

Format (YAML; config/studies/*.yaml are examples, docs/sweeps.md the reference)::

    study: train_sperling                 # name (default: the file name)
    description: ...
    scenario: train_passenger             # either a scenario (name or path) ...
    function: admt_ros.reproduce.train:sperling_cell   # ... or a batch function module:callable
    params: {duration: 40.0}              # fixed parameters of every cell
    grid:                                 # one block, or a list of blocks (their cells concatenated)
      - product: {vehicle: [passenger], track_class: [1, 4, 5, 6], speed: {linspace: [10, 100, 10]}}
      - zip: {controller.k1: [10, 20], controller.k2: [10, 40]}     # equal-length lists, paired
      - cells: [{plant.speed: 30.0, plant.track_class: 4}]          # explicit cells
    metrics: [vertical_ride_comfort]      # keys of the batch result / of the analysis report
    seed: {param: plant.track_seed, from: [plant.track_class], base: 0}   # optional
    plots: {x: speed, lines: track_class, facet: vehicle}                 # optional
    labels: {speed: 'running speed [m/s]'}                                # optional axis texts

A block may combine ``product``, ``zip`` and ``cells``: its cells are the product of the
three (each absent part counts as one empty cell).

Parameter names. Scenario studies: ``plant.<p>`` (a model or plant-node parameter),
``controller.<p>``, ``controller.model.<p>`` (the controller's own plant model),
``reference.<p>``, ``time.duration``, ``time.dt``. Function studies: the function's keyword
arguments (and, if it takes ``**kw``, the names of its ``PARAMS`` specs).

Seeds. Every cell has a seed: the first 4 bytes (big-endian, 0 ... 2**32 - 1) of the
SHA-256 of the canonical JSON of ``{"base": base, "params": {name: value for name in from}}``
(``from``: default every swept parameter; canonical JSON: sorted keys, no spaces, integral
floats written as integers so ``10`` and ``10.0`` give the same seed). The seed is recorded
in results.csv and study.json; it reaches the model only through ``seed.param``, an ordinary
parameter the cell then gets (e.g. ``plant.track_seed``), so cells that share the ``from``
values share a realisation. Without ``seed.param`` the cells run with the parameters as given.

Every error in a study file is one line naming the field (:class:`StudyError`).
"""
from __future__ import annotations

import copy
import hashlib
import itertools
import json
import math
import os
from dataclasses import dataclass, field
from pathlib import Path

from ..core.params import ParameterError
from .base import BOOK_COLUMNS, TIME_PARAMS, StudyError, signature_params  # noqa: F401 (re-exported)

STUDY_FIELDS = ('study', 'description', 'scenario', 'function', 'params', 'grid', 'metrics', 'seed', 'plots',
                'labels')
BLOCK_FIELDS = ('product', 'zip', 'cells')
SEED_FIELDS = ('param', 'from', 'base')
PLOT_FIELDS = ('x', 'y', 'lines', 'facet')


def _kind(v) -> str:
    return {dict: 'a mapping', list: 'a list', str: 'a string', bool: 'true/false', int: 'a number',
            float: 'a number', type(None): 'empty'}.get(type(v), type(v).__name__)


# --------------------------------------------------------------------------- canonical form
def _canon_value(v):
    if isinstance(v, bool) or v is None or isinstance(v, str):
        return v
    if isinstance(v, float):
        if math.isfinite(v) and v.is_integer():
            return int(v)
        return v
    if isinstance(v, int):
        return v
    if isinstance(v, (list, tuple)):
        return [_canon_value(x) for x in v]
    if isinstance(v, dict):
        return {str(k): _canon_value(x) for k, x in v.items()}
    if hasattr(v, 'tolist'):
        return _canon_value(v.tolist())
    return str(v)


def canonical_json(obj) -> str:
    return json.dumps(_canon_value(obj), sort_keys=True, separators=(',', ':'))


def digest(obj, n: int = 16) -> str:
    return hashlib.sha256(canonical_json(obj).encode()).hexdigest()[:n]


def cell_seed(values: dict, base: int = 0) -> int:
    """The documented seed of a cell (module docstring): 0 ... 2**32 - 1."""
    h = hashlib.sha256(canonical_json({'base': int(base), 'params': values}).encode()).digest()
    return int.from_bytes(h[:4], 'big')


# --------------------------------------------------------------------------- values
CAP_ENV = 'ADMT_SWEEP_MAX_CELLS'
MAX_CELLS = 100_000                   # a 10^4 x 10^4 grid reached 3.9 GB in 60 s


def max_cells() -> int:
    """Most cells one study may have (``ADMT_SWEEP_MAX_CELLS``, default 100 000)."""
    try:
        return max(int(os.environ.get(CAP_ENV, MAX_CELLS)), 1)
    except ValueError:
        return MAX_CELLS


def _check_count(n: int, where: str, how: str):
    cap = max_cells()
    if n > cap:
        raise StudyError(where, f'{how} = {n} cells, more than the {cap} a study may have ({CAP_ENV} raises it)')


def _values(name: str, v, where: str) -> list:
    """A grid axis: a list, or {linspace|geomspace: [start, stop, num]} / {arange: [start, stop, step]}."""
    if isinstance(v, list):
        if not v:
            raise StudyError(where, f'{name}: empty list of values (the grid would have no cells)')
        return list(v)
    if isinstance(v, dict) and len(v) == 1:
        (op, args), = v.items()
        if op in ('linspace', 'geomspace', 'arange'):
            if not (isinstance(args, list) and len(args) == 3 and all(
                    isinstance(a, (int, float)) and not isinstance(a, bool) for a in args)):
                raise StudyError(where, f'{name}: {op} needs [start, stop, {"step" if op == "arange" else "num"}] numbers (got {args!r})')
            import numpy as np
            a, b, c = args
            if not all(np.isfinite(float(x)) for x in args):
                raise StudyError(where, f'{name}: {op} needs finite numbers (got {args!r})')
            cap = max_cells()
            if op == 'arange':
                if not c > 0 or b < a:
                    raise StudyError(where, f'{name}: arange needs step > 0 and stop >= start (got {args!r})')
                if (b - a) / c + 1 > cap:
                    raise StudyError(where, f'{name}: arange {args!r} gives {(b - a) / c + 1:.3g} values, more '
                                     f'than the {cap} cells a study may have ({CAP_ENV} raises it)')
                vals = np.arange(a, b + 0.5 * c, c)
            else:
                if not (float(c).is_integer() and c >= 1):
                    raise StudyError(where, f'{name}: {op} num must be an integer >= 1 (got {c!r})')
                if c > cap:
                    raise StudyError(where, f'{name}: {op} num {c:g} is more than the {cap} cells a study may '
                                     f'have ({CAP_ENV} raises it)')
                if op == 'geomspace' and not (a > 0 and b > 0):
                    raise StudyError(where, f'{name}: geomspace needs start, stop > 0 (got {args!r})')
                vals = getattr(np, op)(a, b, int(c))
            return [float(x) for x in vals]
        raise StudyError(where, f'{name}: unknown value generator {op!r}; allowed: linspace, geomspace, arange')
    raise StudyError(where, f'{name}: must be a list of values or {{linspace: [start, stop, num]}} (got {_kind(v)})')


def _block_cells(b, where: str) -> list[dict]:
    if not isinstance(b, dict) or not b:
        raise StudyError(where, f'must be a mapping with product, zip and/or cells (got {_kind(b)})')
    unknown = sorted(set(b) - set(BLOCK_FIELDS))
    if unknown:
        raise StudyError(f'{where}.{unknown[0]}', f'unknown field; allowed: {", ".join(BLOCK_FIELDS)}')
    parts = []
    if 'product' in b:
        p = b['product']
        if not isinstance(p, dict) or not p:
            raise StudyError(f'{where}.product', f'must be a mapping parameter -> values (got {_kind(p)})')
        axes = [[(k, x) for x in _values(k, v, f'{where}.product')] for k, v in p.items()]
        _check_count(math.prod(len(a) for a in axes), f'{where}.product', ' x '.join(str(len(a)) for a in axes))
        parts.append([dict(c) for c in itertools.product(*axes)])
    if 'zip' in b:
        z = b['zip']
        if not isinstance(z, dict) or not z:
            raise StudyError(f'{where}.zip', f'must be a mapping parameter -> values (got {_kind(z)})')
        cols = {k: _values(k, v, f'{where}.zip') for k, v in z.items()}
        lens = {len(v) for v in cols.values()}
        if len(lens) != 1:
            raise StudyError(f'{where}.zip', 'lists of unequal length: ' + ', '.join(f'{k}: {len(v)}' for k, v in cols.items()))
        parts.append([dict(zip(cols, row)) for row in zip(*cols.values())])
    if 'cells' in b:
        c = b['cells']
        if not isinstance(c, list) or not c:
            raise StudyError(f'{where}.cells', f'must be a non-empty list of mappings (got {_kind(c)})')
        for i, x in enumerate(c):
            if not isinstance(x, dict) or not x:
                raise StudyError(f'{where}.cells[{i}]', f'must be a mapping parameter -> value (got {_kind(x)})')
        parts.append([dict(x) for x in c])
    _check_count(math.prod(len(x) for x in parts), where, ' x '.join(str(len(x)) for x in parts))
    out = []
    for combo in itertools.product(*parts):
        cell = {}
        for d in combo:
            dup = set(cell) & set(d)
            if dup:
                raise StudyError(where, f'parameter {sorted(dup)[0]!r} appears in more than one of product/zip/cells')
            cell.update(d)
        out.append(cell)
    return out


# --------------------------------------------------------------------------- study
@dataclass
class Cell:
    index: int
    id: str
    values: dict          # the swept values (and the seed parameter, if any)
    params: dict          # fixed params + values: what the target receives
    seed: int


@dataclass
class Study:
    name: str
    description: str
    source: str
    scenario: str | None
    function: str | None
    params: dict
    grid_cells: list      # swept values per cell, in grid order
    metrics: list
    seed_param: str | None = None
    seed_from: list | None = None
    seed_base: int = 0
    plots: dict = field(default_factory=dict)
    labels: dict = field(default_factory=dict)
    raw: dict = field(default_factory=dict)
    target: object = None  # cells.ScenarioTarget / cells.FunctionTarget (resolved by load/parse)

    @property
    def swept(self) -> list[str]:
        """Parameter names of the grid in order of first appearance."""
        names: list[str] = []
        for c in self.grid_cells:
            for k in c:
                if k not in names:
                    names.append(k)
        return names

    @property
    def columns(self) -> list[str]:
        cols = list(self.swept)
        if self.seed_param and self.seed_param not in cols:
            cols.append(self.seed_param)
        return cols

    def cells(self) -> list[Cell]:
        out = []
        seen = {}
        frm = self.seed_from if self.seed_from is not None else self.swept
        for i, vals in enumerate(self.grid_cells):
            seed = cell_seed({k: vals.get(k, self.params.get(k)) for k in frm}, self.seed_base)
            v = dict(vals)
            if self.seed_param:
                v[self.seed_param] = seed
            params = dict(self.params)
            params.update(v)
            cid = digest({'params': params, 'seed': seed})
            if cid in seen:
                raise StudyError('grid', f'cells {seen[cid]} and {i} have the same parameters '
                                 f'({", ".join(f"{k}={x!r}" for k, x in vals.items())})')
            seen[cid] = i
            out.append(Cell(i, cid, v, params, seed))
        return out

    def fingerprint_parts(self) -> dict:
        """What must not change for a results folder to be resumed (the grid may)."""
        return {'target': {'scenario': self.scenario, 'function': self.function,
                           'resolved': self.target.fingerprint() if self.target is not None else None},
                'params': self.params, 'metrics': list(self.metrics), 'columns': self.columns,
                'seed': {'param': self.seed_param, 'from': self.seed_from, 'base': self.seed_base}}

    def fingerprint(self) -> str:
        return digest(self.fingerprint_parts(), 32)

    def label(self, name: str) -> str:
        """Axis text of a parameter or metric: labels:, else the target's spec, else the name."""
        if name in self.labels:
            return str(self.labels[name])
        if self.target is not None:
            t = self.target.label(name)
            if t:
                return t
        return name


def _str_list(v, where: str, allow_empty=False) -> list[str]:
    if isinstance(v, str):
        v = [v]
    if not isinstance(v, list) or not all(isinstance(x, str) and x for x in v):
        raise StudyError(where, f'must be a list of names (got {_kind(v) if not isinstance(v, list) else v!r})')
    if not v and not allow_empty:
        raise StudyError(where, 'must name at least one')
    return list(v)


def _sub_mapping(data: dict, key: str, fields) -> dict:
    """An optional mapping field (seed, plots) with only the allowed keys."""
    v = data.get(key) or {}
    if not isinstance(v, dict):
        raise StudyError(key, f'must be a mapping with {", ".join(fields)} (got {_kind(v)})')
    bad = sorted(set(v) - set(fields))
    if bad:
        raise StudyError(f'{key}.{bad[0]}', f'unknown field; allowed: {", ".join(fields)}')
    return v


def check_function(path: str, allow_code: bool = False):
    """A study's ``function:`` is a registered sweep target unless ``allow_code``: a function of
    the admt_ros package that declares ``PARAMS`` (what the shipped studies name), named
    ``admt_ros.<module>:<function>``. Anything else (``os:system``, a module outside the
    package, an attribute path) runs code chosen by whoever wrote the study file: refused
    without ``--allow-code`` (docs/sweeps.md), before anything is imported."""
    if allow_code:
        return
    import re
    mod, _, name = path.partition(':')
    why = None
    if not re.fullmatch(r'admt_ros(\.[A-Za-z_][A-Za-z0-9_]*)+', mod) or not re.fullmatch(r'[A-Za-z_][A-Za-z0-9_]*', name):
        why = 'is not a function of the admt_ros package (admt_ros.module:function)'
    else:
        import importlib
        try:
            m = importlib.import_module(mod)
        except ImportError:
            return                        # the target's own check says "cannot import"
        fn = getattr(m, name, None)
        if fn is None:
            return
        if not (callable(fn) and getattr(fn, '__module__', None) == mod and hasattr(fn, 'PARAMS')):
            why = f'is not a registered sweep target (a function of {mod} that declares PARAMS)'
    if why:
        raise StudyError('function', f'{path!r} {why}; a study file that names other code runs it: '
                         'pass --allow-code if you trust this file (docs/sweeps.md)')


def parse(data, source: str = '', *, resolve: bool = True, allow_code: bool = False) -> Study:
    """Check a study mapping and resolve its target (imports the function / loads the
    scenario, validates every cell's parameters and the metric names)."""
    if not isinstance(data, dict):
        raise StudyError('study', f'{source or "study file"}: expected a mapping (got {_kind(data)})')
    unknown = sorted(set(data) - set(STUDY_FIELDS))
    if unknown:
        raise StudyError(unknown[0], f'unknown field; allowed: {", ".join(STUDY_FIELDS)}')
    has_s, has_f = data.get('scenario') is not None, data.get('function') is not None
    if has_s == has_f:
        raise StudyError('scenario', 'a study needs exactly one of scenario (a scenario name or file) '
                         'or function (module:callable)')
    for key in ('study', 'description', 'scenario', 'function'):
        if key in data and data[key] is not None and not isinstance(data[key], str):
            raise StudyError(key, f'must be a string (got {_kind(data[key])})')
    if has_f and ':' not in data['function']:
        raise StudyError('function', f'must be module:callable, e.g. admt_ros.reproduce.train:sperling_cell '
                         f'(got {data["function"]!r})')
    if has_f and resolve:
        check_function(data['function'], allow_code)
    params = data.get('params') or {}
    if not isinstance(params, dict):
        raise StudyError('params', f'must be a mapping parameter -> value (got {_kind(params)})')
    if 'grid' not in data or data['grid'] in (None, [], {}):
        raise StudyError('grid', 'empty: a study needs at least one cell (product, zip or cells)')
    blocks = data['grid'] if isinstance(data['grid'], list) else [data['grid']]
    grid = []
    for i, b in enumerate(blocks):
        where = f'grid[{i}]' if isinstance(data['grid'], list) else 'grid'
        grid.extend(_block_cells(b, where))
        _check_count(len(grid), 'grid', f'{len(grid)} after block {i}')
    if not grid:
        raise StudyError('grid', 'has no cells')
    if 'metrics' not in data:
        raise StudyError('metrics', 'missing: name the metrics to collect (keys of the batch result or report)')
    metrics = _str_list(data['metrics'], 'metrics')
    if len(set(metrics)) != len(metrics):
        raise StudyError('metrics', 'names a metric twice')
    seed = _sub_mapping(data, 'seed', SEED_FIELDS)
    sp = seed.get('param')
    if sp is not None and not (isinstance(sp, str) and sp):
        raise StudyError('seed.param', f'must be a parameter name (got {sp!r})')
    sfrom = _str_list(seed['from'], 'seed.from', allow_empty=True) if 'from' in seed else None
    base = seed.get('base', 0)
    if isinstance(base, bool) or not isinstance(base, int) or base < 0:
        raise StudyError('seed.base', f'must be an integer >= 0 (got {base!r})')
    plots = _sub_mapping(data, 'plots', PLOT_FIELDS)
    labels = data.get('labels') or {}
    if not isinstance(labels, dict) or not all(isinstance(v, str) for v in labels.values()):
        raise StudyError('labels', 'must be a mapping name -> text')
    st = Study(name=str(data.get('study') or Path(source).stem or 'study'), description=str(data.get('description') or ''),
               source=str(source), scenario=data.get('scenario'), function=data.get('function'),
               params=dict(params), grid_cells=grid, metrics=metrics, seed_param=sp, seed_from=sfrom,
               seed_base=base, plots=dict(plots), labels=dict(labels), raw=copy.deepcopy(data))
    names = st.swept
    if sp and sp in names:
        raise StudyError('seed.param', f'{sp!r} is also swept by the grid; the seed parameter is set per cell')
    if sp and sp in st.params:
        raise StudyError('seed.param', f'{sp!r} is also fixed in params')
    for n in sfrom or []:
        if n not in names and n not in st.params:
            raise StudyError('seed.from', f'{n!r} is neither swept nor in params; swept: {", ".join(names)}')
    clash = sorted(set(st.columns) & set(metrics)) or sorted(set(st.columns + metrics) & set(BOOK_COLUMNS))
    if clash:
        raise StudyError('metrics' if clash[0] in metrics else 'grid',
                         f'name {clash[0]!r} is used twice (parameters, metrics and the columns '
                         f'{", ".join(BOOK_COLUMNS)} of results.csv must differ)')
    for k in ('x', 'y', 'lines', 'facet'):
        v = plots.get(k)
        if v is not None and (not isinstance(v, str) or v not in st.columns):
            raise StudyError(f'plots.{k}', f'must be a swept parameter: {", ".join(st.columns)} (got {v!r})')
    st.cells()                     # duplicate cells are refused here
    if resolve:
        from .cells import resolve_target
        st.target = resolve_target(st)
        st.target.check(st)
    return st


def load(path: str | Path, allow_code: bool = False) -> Study:
    """Read a study file (a path, or a name in config/studies/); ``allow_code``: see
    check_function."""
    import yaml
    from ..core.scenario import resolve_config
    try:
        p = resolve_config(path, 'studies')
    except ParameterError:
        import difflib
        from ..core.scenario import config_dir
        names = sorted(q.stem for q in (config_dir() / 'studies').glob('*.yaml'))
        close = difflib.get_close_matches(Path(str(path)).stem, names, n=3, cutoff=0.4)
        hint = f'closest: {", ".join(close)}; ' if close else ''
        raise StudyError('STUDY', f'no study file {str(path)!r} ({hint}shipped studies: {", ".join(names)}; '
                         'or give a path to a study YAML)') from None
    from ..core.scenario import load_yaml_file
    try:
        data = load_yaml_file(p, 'study')   # bounded (depth, values, aliases), UTF-8, a regular file
    except ParameterError as exc:
        raise StudyError('study', str(exc).split(': ', 1)[1] if ': ' in str(exc) else str(exc)) from None
    return parse(data, str(p), allow_code=allow_code)
