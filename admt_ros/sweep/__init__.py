"""Parameter studies (issue 10): one sweep engine for every study and reproduction.

* :mod:`.study` - study files (target, grid, metrics, seeds), one-line errors;
* :mod:`.cells` - one cell of a scenario or batch-function target (never raises);
* :mod:`.engine` - local processes (default) or Dask distributed (``--scheduler``);
* :mod:`.results` - results.csv / study.json, resume rules;
* :mod:`.run` - running and dry-running a study.

docs/sweeps.md describes the file format, the engines and the measured costs.
"""
from .engine import DaskEngine, EngineError, LocalEngine, make_engine, map_cells
from .study import Study, StudyError, cell_seed, load, parse

__all__ = ['DaskEngine', 'EngineError', 'LocalEngine', 'Study', 'StudyError', 'cell_seed', 'load', 'make_engine',
           'map_cells', 'parse']
