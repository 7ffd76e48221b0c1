"""``njit`` for our kernel modules: numba, without the scipy.linalg import its start makes.

On its first kernel call in a process (cached or not) numba loads its lowering registries, and
``numba.np.arraymath`` probes for BLAS at import by importing ``scipy.linalg.cython_blas``,
which runs all of ``scipy.linalg``'s ``__init__`` (0.10-0.17 s of every node's start here,
measured by timing a plant's prewarm with and without it, docs/graph.md "Start-up"). The
probe only decides whether ``np.dot`` and friends may be compiled. numba calls BLAS/LAPACK
through function pointers it imports from scipy on the first call of a compiled routine that
needs them (numba/_helperlib's ``import_cython_function``), and compiling such a routine
imports scipy.linalg itself (``ensure_blas``/``ensure_lapack``), so the probe can be answered
without the import: scipy is there (``find_spec``) and has numba's integer width (numba's own
``_check_lapack_int_width``, which reads ``scipy.__config__``). Models that use LAPACK (the
3PRR's ``np.linalg.eigvalsh``) load scipy.linalg at their first such call, as before; the others
never do. Anything unexpected in numba's layout: the probe runs as numba wrote it."""
from __future__ import annotations

import importlib.util
import sys

from numba import njit  # noqa: F401  (the name our kernel modules import)


def _blas_probe():
    if importlib.util.find_spec('scipy') is None:
        raise ImportError('scipy 0.16+ is required for linear algebra')
    from numba.np import linalg
    linalg._check_lapack_int_width()


def _import_arraymath_lightly() -> None:
    if 'numba.np.arraymath' in sys.modules:
        return
    try:
        from numba.np import linalg
        real = linalg.ensure_blas
        linalg._check_lapack_int_width          # noqa: B018 - numba's layout as expected
    except (ImportError, AttributeError):
        return
    linalg.ensure_blas = _blas_probe            # what arraymath binds and calls once, at import
    try:
        import numba.np.arraymath  # noqa: F401
    finally:
        linalg.ensure_blas = real


_import_arraymath_lightly()
