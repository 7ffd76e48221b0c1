"""Running one cell: a scenario in batch mode (+ the analysis report) or a batch function.

Both targets are small picklable objects; a worker (local process or Dask worker) calls
:func:`run_cell` with one and the cell's parameters. A cell never raises: its outcome is a
row (status ``ok`` or ``failed`` with a one-line error), so one bad cell cannot stop a study.

Metric names
------------
Function targets: the keys of the returned mapping, nested mappings joined with dots
(``positions.centre.vertical.ride_comfort``). Scenario targets: ``samples``, ``t_end_s`` and
the analysis report of the run (the report ``admt-ros analyze`` writes for a bag of the same
run), flattened with the scenario's namespace dropped from topic names::

    tracking.<topic>.<signal>.<mse|rms|max_abs|settling_time>   e.g. tracking.end_effector.|e|.mse
        (<signal>[<unit>] where a signal has entries in several units: tracking.joint_states.*[rad].mse)
    effort.<topic>.<signal>.<rms|peak|total_variation>          e.g. effort.effort_command.s1.rms
    sperling.<topic>.<vertical|lateral>.<ride_quality|ride_comfort>
    <analyzer>.<key>[.<key>]                                    e.g. fourbar.impacts
"""
from __future__ import annotations

import copy
import math
import os
import time
from dataclasses import dataclass

from .base import TIME_PARAMS, StudyError, signature_params, worker_id
from .base import load_callable as _load

#: how many steps the metric probe of a scenario study runs (names only, values unused);
#: plants with IMU outputs run long enough for the report's Sperling section (2.1 s)
PROBE_STEPS = 40


def _node_keys():
    from ..core.scenario import PLANT_NODE_KEYS
    return PLANT_NODE_KEYS


def one_line(exc: BaseException) -> str:
    text = str(exc).strip().splitlines()
    msg = text[0] if text else ''
    return f'{type(exc).__name__}: {msg}' if msg else type(exc).__name__


def _scalar(v):
    if hasattr(v, 'item') and getattr(v, 'ndim', 1) == 0:
        return v.item()
    if hasattr(v, 'tolist'):
        return v.tolist()
    if isinstance(v, tuple):
        return list(v)
    return v


def flatten(d, prefix: str = '', out: dict | None = None) -> dict:
    """Nested mappings -> {'a.b.c': value}; arrays become lists."""
    out = {} if out is None else out
    for k, v in d.items():
        key = f'{prefix}{k}'
        if isinstance(v, dict):
            flatten(v, key + '.', out)
        else:
            out[key] = _scalar(v)
    return out


def flatten_report(rep: dict, ns: str) -> dict:
    """The analysis report as flat metric names (module docstring)."""
    def rel(topic):
        return topic[len(ns) + 1:] if ns and topic.startswith(ns + '/') else topic.lstrip('/')
    out = {}
    units: dict = {}
    for e in rep.get('tracking', []):
        units.setdefault((e['topic'], e['signal']), set()).add(e.get('unit'))
    for e in rep.get('tracking', []):
        sig = e['signal']
        if len(units[(e['topic'], sig)]) > 1:      # e.g. the mean '*' over joints in m and in rad
            sig = f"{sig}[{e.get('unit')}]"
        base = f"tracking.{rel(e['topic'])}.{sig}"
        for k in ('mse', 'rms', 'max_abs', 'settling_time'):
            out[f'{base}.{k}'] = e.get(k)
    for e in rep.get('effort', []):
        base = f"effort.{rel(e['topic'])}.{e['signal']}"
        for k in ('rms', 'peak', 'total_variation'):
            out[f'{base}.{k}'] = e.get(k)
    for e in rep.get('sperling', []):
        base = f"sperling.{rel(e['topic'])}.{e['axis']}"
        for k in ('ride_quality', 'ride_comfort'):
            out[f'{base}.{k}'] = e.get(k)
    skip = {'bag', 'problems', 'skipped_topics', 'tracking', 'effort', 'sperling'}
    for k, v in rep.items():
        if k not in skip and isinstance(v, dict):
            flatten(v, f'{k}.', out)
    out['report_problems'] = len(rep.get('problems', []))
    return out


# --------------------------------------------------------------------------- scenario target
def _split(name: str) -> tuple[str, str]:
    if name in TIME_PARAMS:
        return 'time', name[5:]
    if name.startswith('controller.model.'):
        return 'controller.model', name[len('controller.model.'):]
    head, _, rest = name.partition('.')
    if head in ('plant', 'controller', 'reference') and rest:
        return head, rest
    raise StudyError(name, 'unknown parameter for a scenario study; names are plant.<p>, controller.<p>, '
                     'controller.model.<p>, reference.<p>, time.duration, time.dt')


def apply_params(s, params: dict):
    """A copy of a (resolved) scenario with the study parameters set."""
    s = copy.deepcopy(s)
    for name, v in params.items():
        part, key = _split(name)
        if part == 'time':
            setattr(s, key, float(v))
        elif part == 'plant':
            s.plant.params[key] = v
        elif part == 'controller':
            s.controller.params[key] = v
        elif part == 'controller.model':
            s.controller.model[key] = v
        else:
            s.reference.params[key] = v
    return s


def resolve_scenario(name_or_path):
    """The scenario with every params_file read in (workers on other machines need no files)."""
    from ..core import scenario as scn
    s = scn.load(name_or_path)
    s.plant.params = s.plant.resolved_params(s.plant_node)
    s.plant.params_file = None
    if s.controller is not None:
        s.controller.params = s.controller.resolved_params(s.controller_node)
        s.controller.params_file = None
    if s.reference is not None:
        s.reference.params = s.reference.resolved_params('reference')
        s.reference.params_file = None
    return s


def _specs(spec_list):
    return {p.name: p for p in spec_list}


@dataclass
class ScenarioTarget:
    scenario: object          # a resolved core.scenario.Scenario

    kind = 'scenario'

    @property
    def warm_up(self):
        """A few steps of the scenario on every worker (loads its compiled loop's kernels)."""
        return ('admt_ros.sweep.cells:warm_scenario', self.scenario)

    def fingerprint(self):
        from dataclasses import asdict
        d = asdict(self.scenario)
        d.pop('description', None)
        d.pop('source', None)
        return d

    # -- client side checks -----------------------------------------------------------
    def _spec_sets(self):
        from ..core import registry
        from ..core.node_params import PLANT_NODE_PARAMS
        from ..core.scenario import CONTROLLER_NODE_KEYS
        s = self.scenario
        pcls = registry.plant_class(s.plant.kind)
        sets = {'plant': {**_specs(pcls.PARAMS), **_specs(PLANT_NODE_PARAMS)},
                'controller.model': _specs(pcls.PARAMS)}
        if s.controller is not None:
            ccls = registry.controller_class(s.controller.kind)
            sets['controller'] = {**_specs(ccls.PARAMS), **{k: None for k in CONTROLLER_NODE_KEYS}}
        if s.reference is not None:
            sets['reference'] = _specs(registry.reference_class(s.plant.kind, s.reference.kind).PARAMS)
        return sets

    def spec(self, name):
        part, key = _split(name)
        if part == 'time':
            return None
        return self._spec_sets().get(part, {}).get(key)

    def label(self, name):
        if name in TIME_PARAMS:
            return f'{name} [s]'
        try:
            p = self.spec(name)
        except StudyError:
            return None
        if p is None:
            return None
        return f'{name} [{p.units}]' if p.units else name

    def check_names(self, names):
        sets = self._spec_sets()
        for n in names:
            part, key = _split(n)
            if part == 'time':
                continue
            if part not in sets:
                raise StudyError(n, f'scenario {self.scenario.name!r} has no {part}')
            if key not in sets[part]:
                raise StudyError(n, f'unknown parameter of {part} {self._kind_of(part)!r}; known: '
                                 + ', '.join(sorted(sets[part])))

    def _kind_of(self, part):
        s = self.scenario
        return {'plant': s.plant.kind, 'controller.model': s.plant.kind,
                'controller': s.controller.kind if s.controller else None,
                'reference': s.reference.kind if s.reference else None}[part]

    def check_cell(self, params: dict, k: int):
        """Validate one cell's values with the components' parameter specs (no model built)."""
        from ..core.params import ParameterError, coerce
        s = self.scenario
        merged = {'plant': dict(s.plant.params), 'controller.model': dict(s.plant.params),
                  'controller': dict(s.controller.params) if s.controller else {},
                  'reference': dict(s.reference.params) if s.reference else {}}
        for name, v in params.items():
            if name not in TIME_PARAMS:
                part, key = _split(name)
                merged[part][key] = v
        for name, v in params.items():
            if name in TIME_PARAMS:
                if isinstance(v, bool) or not isinstance(v, (int, float)) or not v > 0:
                    raise StudyError(name, f'cell {k}: must be a number > 0 s (got {v!r})')
                continue
            p = self.spec(name)
            if p is None:
                continue
            try:
                coerce(p, v, merged[_split(name)[0]])
            except ParameterError as exc:
                raise StudyError(name, f'cell {k}: {_strip(exc)}') from None
            except (KeyError, TypeError):
                pass          # a length rule needing a parameter left at its default: the model checks it

    def check(self, study):
        names = list(study.columns) + list(study.params)
        self.check_names(names)
        cells = study.cells()
        for c in cells:
            self.check_cell(c.params, c.index)
        available = self.probe(cells[0].params)
        missing = [m for m in study.metrics if m not in available]
        if missing:
            raise StudyError('metrics', f'unknown metric {missing[0]!r} for scenario {self.scenario.name!r}; '
                             f'available: {", ".join(sorted(available))}')

    def probe(self, params: dict) -> list[str]:
        """Metric names of this scenario: a run of a few steps through the same code."""
        s = apply_params(self.scenario, params)
        dt = s.dt
        if dt is None:
            from ..core import registry
            dt = registry.plant_class(s.plant.kind).default_dt
        probe = PROBE_STEPS * dt
        from ..core import registry
        plant = registry.plant_class(s.plant.kind)(**{k: v for k, v in s.plant.params.items() if k not in _node_keys()})
        if any(o.kind == 'imu' for o in plant.outputs(0.0, plant.initial_state()).values()):
            # the report computes Sperling only on records that resolve its 0.5 Hz band edge
            from ..analysis.sperling import min_duration
            probe = max(probe, min_duration(0.5) + 0.1)
        s.duration = min(s.duration, probe)
        try:
            return list(self.run_scenario(s))
        except Exception as exc:  # noqa: BLE001 - the first cell cannot even start
            raise StudyError('scenario', f'the first cell fails to run: {one_line(exc)}') from None

    # -- worker side ------------------------------------------------------------------
    @staticmethod
    def run_scenario(s) -> dict:
        from ..analysis.report import build_report
        from ..analysis.tracking import SeriesStore
        from ..core import scenario as scn
        from ..core.sim import run
        plant, ctrl, ref = scn.build(s)
        x0 = plant.initial_state()
        outs = plant.outputs(0.0, x0)
        res = run(plant, ctrl, ref, duration=s.duration, dt=s.dt)     # the compiled closed loop if there is one
        if res.error:
            raise RuntimeError(f'the model stopped at {res.error}')
        store = SeriesStore.from_simresult(res, s.namespace, {k: tuple(o.labels) for k, o in outs.items() if o.labels},
                                           output_kinds={k: o.kind for k, o in outs.items()})
        out = flatten_report(build_report(store), s.namespace)
        out['samples'] = len(res.t)
        out['t_end_s'] = float(res.t[-1])
        return out

    def run(self, params: dict) -> dict:
        return self.run_scenario(apply_params(self.scenario, params))


def _strip(exc) -> str:
    msg = str(exc)
    pre = f"parameter '{getattr(exc, 'name', '')}': "
    return msg[len(pre):] if msg.startswith(pre) else msg


def warm_scenario(s):
    """Worker warm-up of a scenario study: its first steps (numba kernels loaded or compiled)."""
    from ..core import registry
    s = copy.deepcopy(s)
    dt = s.dt or registry.plant_class(s.plant.kind).default_dt
    s.duration = min(s.duration, PROBE_STEPS * dt)
    try:
        ScenarioTarget.run_scenario(s)
    except Exception:  # noqa: BLE001 - a warm-up only; the cells report their own errors
        pass


# --------------------------------------------------------------------------- function target
_FN_CACHE: dict = {}


def _function(path: str):
    fn = _FN_CACHE.get(path)
    if fn is None:
        fn = _FN_CACHE[path] = _load(path)
    return fn


@dataclass
class FunctionTarget:
    path: str

    kind = 'function'

    def fingerprint(self):
        return {'function': self.path}

    def fn(self):
        return _function(self.path)

    @property
    def warm_up(self):
        """``fn.WARM_UP``: 'module:function' run once on every worker before its first cell."""
        return getattr(self.fn(), 'WARM_UP', None)

    def specs(self) -> dict:
        """Param specs of the function's parameters: ``fn.PARAMS`` (a tuple, or a callable
        returning one, so the declaring module need not import the model at load time)."""
        sp = getattr(self.fn(), 'PARAMS', ()) or ()
        return _specs(sp() if callable(sp) else sp)

    def metric_units(self) -> dict:
        m = getattr(self.fn(), 'METRICS', None)
        if m is None:
            return {}
        return dict(m) if isinstance(m, dict) else {k: '' for k in m}

    def label(self, name):
        units = getattr(self.fn(), 'UNITS', {}) or {}
        p = self.specs().get(name)
        u = units.get(name) or (p.units if p is not None else None) or self.metric_units().get(name)
        return f'{name} [{u}]' if u else None

    def check(self, study):
        try:
            fn = self.fn()
        except (ImportError, AttributeError) as exc:
            raise StudyError('function', f'cannot import {self.path} ({one_line(exc)})') from None
        if not callable(fn):
            raise StudyError('function', f'{self.path} is not callable')
        names, required, var = signature_params(fn)
        specs = self.specs()
        known = set(names) | (set(specs) if var else set())
        given = list(study.columns) + list(study.params)
        for n in given:
            if n not in known:
                raise StudyError(n, f'unknown parameter of {self.path}; known: {", ".join(sorted(known))}')
        for n in required:
            if n not in given:
                raise StudyError('params', f'{self.path} needs parameter {n!r} (in params or the grid)')
        from ..core.params import ParameterError, coerce
        for c in study.cells():
            for n, v in c.params.items():
                if n in specs:
                    try:
                        coerce(specs[n], v, c.params)
                    except ParameterError as exc:
                        raise StudyError(n, f'cell {c.index}: {_strip(exc)}') from None
                    except (KeyError, TypeError):
                        pass
        declared = self.metric_units()
        if declared:
            missing = [m for m in study.metrics if m not in declared]
            if missing:
                raise StudyError('metrics', f'unknown metric {missing[0]!r} of {self.path}; available: '
                                 f'{", ".join(sorted(declared))}')

    def run(self, params: dict) -> dict:
        res = self.fn()(**params)
        if not isinstance(res, dict):
            raise TypeError(f'{self.path} returned {type(res).__name__}, not a mapping of metrics')
        return flatten(res)


def resolve_target(study):
    if study.scenario is not None:
        from ..core.params import ParameterError
        try:
            return ScenarioTarget(resolve_scenario(study.scenario))
        except StudyError:
            raise
        except ParameterError as exc:
            raise StudyError('scenario', f'{study.scenario}: {exc}') from None
    return FunctionTarget(study.function)


# --------------------------------------------------------------------------- the task
def run_cell(task: dict) -> dict:
    """Worker entry point: ``task`` = {'target', 'cell', 'params', 'metrics'} -> result row."""
    t0, c0 = time.perf_counter(), time.process_time()
    row = {'cell': task['cell'], 'status': 'ok', 'error': '', 'metrics': {}, 'worker': worker_id()}
    try:
        res = task['target'].run(task['params'])
        missing = [m for m in task['metrics'] if m not in res]
        if missing:
            row['status'] = 'failed'
            row['error'] = (f"metric {missing[0]!r} not in this cell's result; available: "
                            + ', '.join(sorted(res))[:2000])
            row['unknown_metric'] = missing[0]
        row['metrics'] = {m: _finite_or_text(res[m]) for m in task['metrics'] if m in res}
    except Exception as exc:  # noqa: BLE001 - a failing cell is recorded, the study goes on
        row['status'] = 'failed'
        row['error'] = one_line(exc)
    row['wall_s'] = time.perf_counter() - t0
    row['cpu_s'] = time.process_time() - c0
    row['pid'] = os.getpid()
    return row


def _finite_or_text(v):
    if isinstance(v, float) and not math.isfinite(v):
        return repr(v)        # 'nan' / 'inf' written as text, never silently dropped
    return v
