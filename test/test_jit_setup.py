"""core/jit.py: our kernels load numba without the scipy.linalg import of numba's BLAS probe,
and numba's linear algebra still works (its LAPACK comes from scipy on the first call)."""
import subprocess
import sys

import numpy as np


def _run(code):
    p = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True, timeout=300)
    assert p.returncode == 0, p.stderr[-2000:]
    return p.stdout.strip().splitlines()


def test_a_continuum_kernel_call_imports_no_scipy_linalg():
    out = _run('import sys, numpy as np\n'
               'from admt_ros.core import registry\n'
               'm = registry.plant_class("continuum")()\n'
               'x = np.array(m.initial_state(), float)\n'
               'y = m.step(0.0, x.copy(), np.zeros(len(m.input_names)), m.default_dt)\n'
               'from numba.np import arraymath\n'
               'print(bool(np.all(np.isfinite(y))), arraymath._HAVE_BLAS, "scipy.linalg" in sys.modules)')
    assert out[-1] == 'True True False'


def test_numba_blas_works_after_the_light_probe():
    """A function compiled after the light start that calls BLAS (np.dot: numba's typing asks
    the probe's answer, its code takes ddot from scipy's cython_blas) gives numpy's answer, and
    scipy.linalg is loaded by then. (LAPACK through cached kernels: the 3PRR test below; a new
    np.linalg.solve compiles for ~15 s, too long for the suite.)"""
    out = _run('import sys, numpy as np\n'
               'import admt_ros.core.jit\n'
               'from numba import njit\n'
               'f = njit(lambda A, b: np.dot(A, b))\n'
               'A = np.array([[4.0, 1.0], [2.0, 3.0]]); b = np.array([1.0, 2.0])\n'
               'print(repr(f(A, b).tolist()), "scipy.linalg" in sys.modules)')
    got, linalg = out[-1].rsplit(' ', 1)
    A = np.array([[4.0, 1.0], [2.0, 3.0]])
    b = np.array([1.0, 2.0])
    assert np.allclose(eval(got), A @ b, rtol=0, atol=1e-12)
    assert linalg == 'True'


def test_the_prr3_model_steps_with_its_lapack_calls():
    """The 3PRR's cached kernels call LAPACK (np.linalg.eigvalsh in its post-step check): their first call loads it."""
    out = _run('import sys, numpy as np\n'
               'from admt_ros.core import registry\n'
               'm = registry.plant_class("prr3")()\n'
               'x = np.array(m.initial_state(), float)\n'
               'y = m.step(0.0, x.copy(), np.zeros(len(m.input_names)), m.default_dt)\n'
               'print(bool(np.all(np.isfinite(y))), "scipy.linalg" in sys.modules)')
    assert out[-1] == 'True True'


def test_warmup_compiles_the_batch_options_no_scenario_selects():
    """`admt-ros warmup` (no names) also compiles what the reproduce commands call beyond the
    scenarios: the continuum's rk4 integrator, the four-bar's run, the train's block runs, the
    3PRR's forward kinematics and the synthesis's path tracker (one complex version for every homotopy)."""
    from admt_ros import warmup_cli
    from admt_ros.models import continuum_kernels as CK, fourbar_core as FC, prr3_kernels as PK, train_mbs as TM
    from admt_ros.synthesis import hcm_kernels as HK
    assert len(warmup_cli.warm_up_batch_options()) == 5
    for f in (CK.rk4_bounded_advance, FC.run_profile, TM._run_block_linear, TM._run_block_nl, PK.project,
              HK.track_rows):
        assert f.signatures, f.__name__
    assert {str(sig[0].dtype) for sig in HK.track_rows.signatures} == {'complex128'}    # real homotopies too
