"""Scenarios: which plant, controller, reference, time mode, duration and recording.

A scenario is a YAML file in ``config/scenarios/`` (or any path)::

    scenario: continuum_circle_smbsc
    description: Case 3 of the continuum paper, SMBSC.
    namespace: /continuum
    plant:
      kind: continuum
      params_file: continuum.yaml      # relative to config/ ; optional
      params: {}                       # overrides
    controller:                        # optional (train and four-bar run without)
      kind: smbsc
      params_file: smbsc.yaml
      params: {}
      model: {}                        # overrides of the controller's own plant model
    reference:
      kind: circle
      params: {}
    time: {mode: lockstep, dt: 0.001, duration: 10.0}
    record: {topics: []}               # empty: every topic of the graph

The batch path (:func:`build`) and the ROS harness read the same file, so both run
the same objects with the same parameters.
"""
from __future__ import annotations

import copy
import os
import sys
from dataclasses import dataclass, field
from pathlib import Path

import yaml

from . import registry
from .node_params import PLANT_NODE_PARAMS
from .params import ParameterError, load_params_yaml, merge_params

TIME_MODES = ('lockstep', 'realtime')
# controller-node parameters that are not the law's own
CONTROLLER_NODE_KEYS = ('plant', 'reference', 'model_mass_scale', 'joints', 'wait_for_subscribers')


def config_dir() -> Path:
    """The package's config/ folder: the source tree, or share/admt_ros/config."""
    here = Path(__file__).resolve().parents[2] / 'config'
    if here.is_dir():
        return here
    for base in [Path(sys.prefix)] + [Path(p) for p in os.environ.get('AMENT_PREFIX_PATH', '').split(os.pathsep) if p]:
        cand = base / 'share' / 'admt_ros' / 'config'
        if cand.is_dir():
            return cand
    raise FileNotFoundError('admt_ros config/ folder not found')


def resolve_config(path: str | Path, sub: str = '') -> Path:
    """A path as given, else relative to config/<sub>, trying a .yaml suffix."""
    p = Path(path)
    cands = [p, config_dir() / sub / p, config_dir() / p]
    cands += [c.with_suffix('.yaml') for c in cands if c.suffix == '']
    for c in cands:
        if c.is_file():
            return c
    raise ParameterError('scenario' if sub == 'scenarios' else 'params_file',
                         f'file not found: {path} (looked in {config_dir() / sub})')


@dataclass
class Component:
    kind: str
    params_file: str | None = None
    params: dict = field(default_factory=dict)
    model: dict = field(default_factory=dict)

    def resolved_params(self, node_name: str) -> dict:
        """params_file (section for node_name or /**) overlaid with inline params."""
        base = load_params_yaml(resolve_config(self.params_file), node_name) if self.params_file else {}
        return merge_params(base, self.params)


@dataclass
class Scenario:
    name: str
    plant: Component
    controller: Component | None
    reference: Component | None
    namespace: str = ''
    mode: str = 'lockstep'
    dt: float | None = None
    duration: float = 1.0
    real_time_factor: float = 1.0
    record_topics: list = field(default_factory=list)
    description: str = ''
    source: str = ''
    extra: dict = field(default_factory=dict)

    @property
    def plant_node(self) -> str:
        return f'{self.plant.kind}_plant'

    @property
    def controller_node(self) -> str | None:
        return f'{self.controller.kind}_controller' if self.controller else None

    def with_overrides(self, duration=None, dt=None, mode=None) -> 'Scenario':
        s = copy.deepcopy(self)
        if duration is not None:
            s.duration = float(duration)
        if dt is not None:
            s.dt = float(dt)
        if mode is not None:
            s.mode = mode
        return s


def _component(d, where: str) -> Component | None:
    if d is None:
        return None
    if isinstance(d, str):
        d = {'kind': d}
    if not isinstance(d, dict) or 'kind' not in d:
        raise ParameterError(where, 'needs a mapping with a "kind"')
    unknown = set(d) - {'kind', 'params_file', 'params', 'model'}
    if unknown:
        raise ParameterError(f'{where}.{sorted(unknown)[0]}', 'unknown field; allowed: kind, params_file, params, model')
    return Component(kind=str(d['kind']), params_file=d.get('params_file'),
                     params=dict(d.get('params') or {}), model=dict(d.get('model') or {}))


def parse(data: dict, source: str = '') -> Scenario:
    if not isinstance(data, dict):
        raise ParameterError('scenario', f'{source}: expected a mapping')
    known = {'scenario', 'description', 'namespace', 'plant', 'controller', 'reference', 'time', 'record', 'extra'}
    unknown = set(data) - known
    if unknown:
        raise ParameterError(sorted(unknown)[0], f'unknown scenario field in {source}; allowed: {", ".join(sorted(known))}')
    if 'plant' not in data:
        raise ParameterError('plant', f'{source}: a scenario needs a plant')
    plant = _component(data['plant'], 'plant')
    registry.plant_class(plant.kind)
    ctrl = _component(data.get('controller'), 'controller')
    if ctrl:
        registry.controller_class(ctrl.kind)
    ref = _component(data.get('reference'), 'reference')
    if ref:
        registry.reference_class(plant.kind, ref.kind)
    tm = dict(data.get('time') or {})
    mode = tm.get('mode', 'lockstep')
    if mode not in TIME_MODES:
        raise ParameterError('time.mode', f'must be one of {", ".join(TIME_MODES)} (got {mode!r})')
    duration = float(tm.get('duration', 1.0))
    if not duration > 0:
        raise ParameterError('time.duration', f'must be > 0 s (got {duration})')
    dt = tm.get('dt')
    if dt is not None and not float(dt) > 0:
        raise ParameterError('time.dt', f'must be > 0 s (got {dt})')
    rtf = float(tm.get('real_time_factor', 1.0))
    if not rtf > 0:
        raise ParameterError('time.real_time_factor', f'must be > 0 (got {rtf})')
    rec = data.get('record') or {}
    ns = str(data.get('namespace', '/' + plant.kind))
    if ns and not ns.startswith('/'):
        ns = '/' + ns
    return Scenario(name=str(data.get('scenario', Path(source).stem or 'scenario')), plant=plant,
                    controller=ctrl, reference=ref, namespace=ns.rstrip('/'), mode=mode,
                    dt=None if dt is None else float(dt), duration=duration, real_time_factor=rtf,
                    record_topics=list(rec.get('topics') or []), description=str(data.get('description', '')),
                    source=source, extra=dict(data.get('extra') or {}))


def load(path_or_name: str | Path) -> Scenario:
    path = resolve_config(path_or_name, 'scenarios')
    try:
        data = yaml.safe_load(path.read_text())
    except yaml.YAMLError as exc:
        raise ParameterError('scenario', f'{path}: not valid YAML ({exc.__class__.__name__})') from None
    return parse(data, str(path))


def list_scenarios() -> list[str]:
    return sorted(p.stem for p in (config_dir() / 'scenarios').glob('*.yaml'))


# --- building the pure objects ----------------------------------------------------------

# plant-node parameters a scenario may set beside the model's own; the batch path drops them
# (e.g. the four-bar's wait_for_command: false)
PLANT_NODE_KEYS = tuple(p.name for p in PLANT_NODE_PARAMS)


def build_plant(s: Scenario):
    cls = registry.plant_class(s.plant.kind)
    params = s.plant.resolved_params(s.plant_node)
    return cls(**{k: v for k, v in params.items() if k not in PLANT_NODE_KEYS})


def controller_model_params(plant_params: dict, model_overrides: dict, mass_scale: float, plant_cls) -> dict:
    """The controller's own plant-model parameters: plant defaults/file + overrides, masses scaled."""
    p = dict(plant_params)
    p.update(model_overrides)
    if mass_scale != 1.0:
        for name in plant_cls.MASS_PARAMS:
            if name in p or any(sp.name == name for sp in plant_cls.PARAMS):
                v = p.get(name, next(sp.default for sp in plant_cls.PARAMS if sp.name == name))
                p[name] = [x * mass_scale for x in v] if isinstance(v, (list, tuple)) else v * mass_scale
    return p


def split_controller_params(params: dict) -> tuple[dict, dict, float]:
    """Controller node params -> (law params, model.* overrides, model_mass_scale)."""
    law, model = {}, {}
    scale = 1.0
    for k, v in params.items():
        if k.startswith('model.'):
            model[k[6:]] = v
        elif k == 'model_mass_scale':
            scale = float(v)
        elif k in CONTROLLER_NODE_KEYS or k.startswith('reference.'):
            continue  # node-level: which plant, which reference (handled by the caller)
        else:
            law[k] = v
    return law, model, scale


def build_controller(s: Scenario, plant_params: dict | None = None):
    if s.controller is None:
        return None
    from .joint_map import select
    plant_cls = registry.plant_class(s.plant.kind)
    ccls = registry.controller_class(s.controller.kind)
    raw = s.controller.resolved_params(s.controller_node)
    law, model_over, scale = split_controller_params(raw)
    model_over.update(s.controller.model)
    pp = plant_params if plant_params is not None else s.plant.resolved_params(s.plant_node)
    plant_tmp = plant_cls(**{k: v for k, v in pp.items() if k not in PLANT_NODE_KEYS})
    model = None
    if ccls.needs_model:
        mp = controller_model_params(pp, model_over, scale, plant_cls)
        model = plant_cls(**{k: v for k, v in mp.items() if k not in PLANT_NODE_KEYS}).joint_dynamics()
        if model is None:
            raise ParameterError('controller', f'{s.controller.kind} needs a model; plant {s.plant.kind!r} provides none')
    return select(ccls(len(plant_tmp.input_names), model, **law), plant_tmp, raw.get('joints') or [])


def build_reference(s: Scenario, plant):
    if s.reference is None:
        return None
    cls = registry.reference_class(s.plant.kind, s.reference.kind)
    ref = cls(plant, **s.reference.resolved_params('reference'))
    ref.check(s.duration)
    return ref


def build(s: Scenario):
    """(plant, controller, reference) for the batch path."""
    plant = build_plant(s)
    ctrl = build_controller(s, plant.params)
    ref = build_reference(s, plant)
    return plant, ctrl, ref


def run_batch(s: Scenario, **kw):
    from .sim import simulate
    plant, ctrl, ref = build(s)
    return simulate(plant, ctrl, ref, duration=s.duration, dt=s.dt, **kw)
