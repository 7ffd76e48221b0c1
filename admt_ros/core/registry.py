"""Name -> class registry for plants, control laws and references (lazy imports).

A new plant or controller registers here with one line; the generic nodes, the batch
simulator, the harness and the CLI then all know it. Code outside this package registers
from a module named in ``$ADMT_ROS_PLUGINS`` (comma-separated module names, imported on the
first look-up in every process, the nodes the harness starts included)::

    # mypkg/admt_plugin.py
    from admt_ros.core import registry
    registry.PLANTS['pendulum'] = 'mypkg.pendulum:Pendulum'
    registry.CONTROLLERS['pd'] = 'mypkg.pd:PD'

Worked example: docs/guide/extend.md.
"""
from __future__ import annotations

import importlib
import os

from .params import ParameterError

PLANTS = {
    'continuum': 'admt_ros.models.continuum:ContinuumArm',
    'prr3': 'admt_ros.models.prr3:Prr3Robot',
    'fourbar': 'admt_ros.models.fourbar:FourBarPlant',
    'train': 'admt_ros.models.train:TrainPlant',
}

CONTROLLERS = {
    'smbsc': 'admt_ros.control.smbsc:SMBSC',
    'fl': 'admt_ros.control.fl:FeedbackLinearization',
    'fuzzy': 'admt_ros.control.fuzzy:MamdaniFuzzy',
}

# References usable with any plant; plants add their own in ``PlantModel.REFERENCES``.
GENERIC_REFERENCES = {
    'constant': 'admt_ros.core.references:ConstantReference',
    'sine': 'admt_ros.core.references:SineReference',
}


PLUGINS_ENV = 'ADMT_ROS_PLUGINS'
_plugins_loaded: set = set()


def load_plugins() -> None:
    """Import every module named in $ADMT_ROS_PLUGINS (once each); a missing one is a ParameterError."""
    for mod in filter(None, (m.strip() for m in os.environ.get(PLUGINS_ENV, '').split(','))):
        if mod in _plugins_loaded:
            continue
        try:
            importlib.import_module(mod)
        except ImportError as exc:
            raise ParameterError(PLUGINS_ENV, f'cannot import plugin module {mod!r} ({exc})') from None
        _plugins_loaded.add(mod)


def _load(path: str):
    mod, _, name = path.partition(':')
    return getattr(importlib.import_module(mod), name)


def check_kind(what: str, kind: str) -> None:
    """ParameterError for an unknown plant / controller kind (imports nothing)."""
    load_plugins()
    table = PLANTS if what == 'plant' else CONTROLLERS
    if kind not in table:
        raise ParameterError(what, f'unknown {what} {kind!r}; allowed: {", ".join(table)}')


def plant_class(kind: str):
    check_kind('plant', kind)
    return _load(PLANTS[kind])


def controller_class(kind: str):
    check_kind('controller', kind)
    return _load(CONTROLLERS[kind])


def reference_kinds(plant_kind: str) -> dict:
    load_plugins()
    refs = dict(GENERIC_REFERENCES)
    refs.update(getattr(plant_class(plant_kind), 'REFERENCES', {}))
    return refs


def reference_class(plant_kind: str, kind: str):
    refs = reference_kinds(plant_kind)
    if kind not in refs:
        raise ParameterError('reference', f'unknown reference {kind!r} for plant {plant_kind!r}; '
                             f'allowed: {", ".join(refs)}')
    return _load(refs[kind])
