"""``admt-ros validate FILE...``: check scenario and study files without running them.

A scenario is loaded by the same parser `run` uses and its plant, controller and reference are
built (every parameter checked against its definition: docs/scenarios.md, docs/parameters.md);
a study is loaded as `sweep` loads it (every cell's parameters and the metric names checked).
Prints one ``ok:`` line per good file, one error line naming the field per bad one.
Exit status: 0 every file is good, 2 at least one is refused.
"""
from __future__ import annotations

import sys
from pathlib import Path


def add_arguments(p):
    p.add_argument('files', nargs='+', metavar='FILE',
                   help='scenario or study YAML files (paths, or names in config/scenarios/, config/studies/)')


def _study_module():
    import importlib
    for mod in ('admt_ros.sweep.study', 'admt_ros.core.sweep.study'):    # the sweep package moved once
        try:
            return importlib.import_module(mod)
        except ModuleNotFoundError:
            continue
    raise ModuleNotFoundError('admt_ros sweep study module')


def kind_of(path: str) -> str:
    """'scenario' or 'study', from the file's fields (a name: where it is found)."""
    from .core.scenario import config_dir
    p = Path(path)
    if not p.is_file():
        for sub in ('scenarios', 'studies'):
            for c in (config_dir() / sub / p, config_dir() / sub / f'{p}.yaml'):
                if c.is_file():
                    return 'scenario' if sub == 'scenarios' else 'study'
        return 'scenario'            # the scenario loader names the closest scenarios
    from .core.params import ParameterError
    from .core.scenario import load_yaml_file
    try:
        data = load_yaml_file(p, 'FILE')     # bounded: the loaders report what is wrong
    except ParameterError:                   # guess from the bytes: the study loader then says why
        try:
            with open(p, 'rb') as fh:
                head = fh.read(1 << 16)
        except OSError:
            return 'scenario'
        return 'study' if b'plant:' not in head and (b'grid:' in head or b'function:' in head) else 'scenario'
    if isinstance(data, dict) and 'plant' not in data and ({'grid', 'metrics', 'function'} & set(map(str, data))):
        return 'study'
    return 'scenario'


def check_scenario(path: str) -> str:
    from .core import scenario as scn
    s = scn.load(path)
    plant, ctrl, ref = scn.build(s)
    loop = f'{s.plant.kind} + {s.controller.kind}' if s.controller else f'{s.plant.kind} (no controller)'
    dt = s.dt if s.dt is not None else getattr(plant, 'dt', None)
    return (f'scenario {s.name}: {loop}' + (f', reference {s.reference.kind}' if s.reference else '')
            + f', {s.mode}, {s.duration:g} s' + (f' at dt {dt:g} s' if dt else '')
            + f'; {len(plant.input_names)} inputs, {len(plant.joint_names)} joints; every parameter checked')


def check_study(path: str) -> str:
    st = _study_module()
    s = st.load(path)
    target = s.scenario or s.function
    return f'study {s.name}: {len(s.grid_cells)} cells of {target}, metrics {", ".join(map(str, s.metrics))}'


def run(args) -> int:
    from .core.params import ParameterError
    bad = 0
    for f in args.files:
        kind = kind_of(f)
        try:
            line = (check_study if kind == 'study' else check_scenario)(f)
        except ParameterError as exc:
            print(f'admt-ros validate: {f}: error: {exc}', file=sys.stderr)
            bad += 1
            continue
        print(f'ok: {line}')
    return 2 if bad else 0
