"""Four-bar sweeps on the sweep engine: :func:`sweep` (metrics against one parameter),
:func:`bifurcation` (Poincare points against one parameter) and :func:`impacts_vs_stiffness`
(Fig. 17). ``engine`` (any of them): an engine already made, shared by several maps (the
reproduction's: its workers start and warm once). The cells are
:mod:`admt_ros.analysis.nonlinear`'s (``_run_case``,
:func:`~admt_ros.analysis.nonlinear.poincare_cell`); this module only maps them over local
processes or a Dask cluster (``scheduler``), so analysis never imports the sweep engine.
"""
from __future__ import annotations

import os
from typing import Callable, Mapping, Sequence

import numpy as np

from ..analysis import nonlinear as nl


def parallel_map(fn: Callable, items: Sequence, workers: int | None = None, progress: bool = True,
                 desc: str = 'sweep', scheduler: str | None = None, engine=None) -> list:
    """Map over the sweep engine (admt_ros.sweep: local processes, default all cores, or the Dask
    cluster at ``scheduler``), keeping order, with progress. ``engine``: one already made
    (:func:`make_engine`), shared by several maps so that its workers start and warm once."""
    from ..sweep.engine import map_cells
    items = list(items)
    if engine is not None:
        return map_cells(fn, items, engine=engine, progress=progress, desc=desc)
    workers = workers or os.cpu_count() or 1
    if len(items) <= 1 and not scheduler:
        workers = 1
    return map_cells(fn, items, workers=workers, scheduler=scheduler, progress=progress, desc=desc,
                     warm_up=nl.WARM_UP if workers > 1 or scheduler else None)


def _poincare_task(kw):
    return nl.poincare_cell(**kw)


def sweep(name: str, values: Sequence, base: Mapping | None = None, duration: float = 5.16, dt: float = 1e-3,
          transient_cycles: int = 0, workers: int | None = None, progress: bool = True,
          scheduler: str | None = None, engine=None) -> list[dict]:
    """Run the four-bar for every value of parameter ``name`` (other params from ``base``), on the
    sweep engine (local processes, or the Dask cluster at ``scheduler``)."""
    base = dict(base or {})
    jobs = []
    for v in values:
        p = dict(base)
        p[name] = v
        jobs.append((p, duration, dt, transient_cycles))
    res = parallel_map(nl._run_case, jobs, workers, progress, desc=f'sweep {name}', scheduler=scheduler,
                       engine=engine)
    for v, r in zip(values, res):
        r['value'] = v
    return res


def bifurcation(name: str, values: Sequence, base: Mapping | None = None, cycles: int = 30,
                transient_cycles: int = 10, dt: float = 1e-3, workers: int | None = None,
                progress: bool = True, scheduler: str | None = None, engine=None) -> dict:
    """Bifurcation diagram: stroboscopic coupler velocity after the transient vs a parameter.

    Returns {'values': [...], 'points': [array of omega3 per value], 'distinct': [...]}.
    """
    base = dict(base or {})
    jobs = []
    for v in values:
        p = dict(base)
        p[name] = v
        jobs.append(dict(p, cycles=cycles, transient_cycles=transient_cycles, dt=dt))
    res = parallel_map(_poincare_task, jobs, workers, progress, desc=f'bifurcation {name}', scheduler=scheduler,
                       engine=engine)
    pts = [np.asarray(r['poincare_omega3']) for r in res]
    return {'parameter': name, 'values': list(values), 'points': pts,
            'distinct': [nl.distinct_points(p) for p in pts], 'impacts': [r['impacts'] for r in res]}


def impacts_vs_stiffness(stiffnesses: Sequence[float], base: Mapping | None = None, duration: float = 5.16,
                         workers: int | None = None, progress: bool = True, scheduler: str | None = None,
                         engine=None) -> dict:
    """Fig. 17: impacts (and peaks) against the compliant joint stiffness K1."""
    base = dict(base or {})
    base.setdefault('configuration', 'clearance_compliant')
    res = sweep('compliant_stiffness', list(stiffnesses), base, duration, workers=workers, progress=progress,
                scheduler=scheduler, engine=engine)
    return {'stiffness': list(stiffnesses), 'impacts': [r['impacts'] for r in res],
            'max_contact_force_n': [r['max_contact_force_n'] for r in res],
            'follower_max_accel_rad_s2': [r['follower_max_accel_rad_s2'] for r in res]}
