"""A first start after an install says that it compiles the numba kernels (node_util.JitNotice)."""
import importlib
import sys


def test_cold_kernels_are_announced_once_and_not_when_cached(tmp_path, monkeypatch):
    pkg = tmp_path / 'admt_jit_probe'
    pkg.mkdir()
    (pkg / '__init__.py').write_text('')
    (pkg / 'kern.py').write_text('from numba import njit\n\n\n@njit(cache=True)\ndef twice(x):\n    return 2.0 * x\n')
    monkeypatch.syspath_prepend(str(tmp_path))
    from admt_ros.ros.node_util import JitNotice, cold_jit_modules
    mod = importlib.import_module('admt_jit_probe.kern')
    try:
        cold = cold_jit_modules('admt_jit_probe')
        assert [n for n, _ in cold] == ['admt_jit_probe.kern'] and cold[0][1] == str(pkg / '__pycache__')
        lines = []

        class Log:
            info = lines.append
        with JitNotice(Log(), 'admt_jit_probe'):
            assert mod.twice(2.0) == 4.0              # compiles and writes the cache
        assert lines[0].startswith('compiling the numba kernels of kern once (none cached yet in ')
        assert lines[1].startswith('numba kernels compiled and cached in ')
        assert cold_jit_modules('admt_jit_probe') == []       # cached now: a later start says nothing
    finally:
        for name in [n for n in sys.modules if n.startswith('admt_jit_probe')]:
            del sys.modules[name]
