"""A module imported on its first attribute access (``K = lazy_module('pkg.kernels')``).

The model modules reach their numba kernels through one, so that importing a model (the CLI
building a graph description, ``registry.plant_class``) imports no numba: only a kernel call
does. The first access imports the module the usual way (``importlib.import_module``, under
the import lock, so threads are safe) and keeps each attribute it hands out on the proxy; a
later ``K.name`` is a plain instance-attribute lookup."""
from __future__ import annotations

import importlib


class LazyModule:
    def __init__(self, name: str):
        self.__dict__['_lazy_name'] = name

    def __getattr__(self, attr):
        if attr.startswith('__'):           # copy/pickle/inspect probing: not a reason to import
            raise AttributeError(attr)
        value = getattr(importlib.import_module(self._lazy_name), attr)
        self.__dict__[attr] = value
        return value

    def __repr__(self):
        return f'<lazy module {self._lazy_name!r}>'


def lazy_module(name: str) -> LazyModule:
    return LazyModule(name)


def forward(module_name: str, names, lazy: LazyModule):
    """A module ``__getattr__`` serving ``names`` from ``lazy`` (the kernels a module used to
    import into its own namespace: ``from admt_ros.models.continuum import tip`` still works)."""
    names = frozenset(names)

    def __getattr__(name):
        if name in names:
            return getattr(lazy, name)
        raise AttributeError(f'module {module_name!r} has no attribute {name!r}')
    return __getattr__
