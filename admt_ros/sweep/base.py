"""What every part of the sweep engine shares (study, cells, engine, results, run import it;
it imports none of them): the one-line error, the reserved columns, loading a
``'module:function'`` target and naming a worker.
"""
from __future__ import annotations

import importlib
import inspect
import os
import socket
from typing import Callable

from ..core.params import ParameterError

TIME_PARAMS = {'time.duration': 's', 'time.dt': 's'}
#: bookkeeping columns of results.csv
BOOK_COLUMNS = ('cell', 'seed', 'status', 'error', 'wall_s', 'cpu_s', 'worker')


class StudyError(ParameterError):
    """A refused study file or option; ``str()`` is one line naming the field."""

    def __init__(self, field_name: str, message: str):
        # command-line arguments (--out, STUDY) are named as argparse names them
        ValueError.__init__(self, f'argument {field_name}: {message}' if field_name.startswith('--') or
                            field_name.isupper() else f"study field '{field_name}': {message}")
        self.name = field_name


def load_callable(path: str) -> Callable:
    """``'module:attr.attr'`` -> the object (a study's function, a worker's warm-up)."""
    mod, _, name = path.partition(':')
    obj = importlib.import_module(mod)
    for part in name.split('.') if name else ():
        obj = getattr(obj, part)
    return obj


def worker_id() -> str:
    return f'{socket.gethostname()}:{os.getpid()}'


def signature_params(fn) -> tuple[list[str], list[str], bool]:
    """(all keyword names, names without default, takes **kw) of a batch function."""
    sig = inspect.signature(fn)
    names, required, var = [], [], False
    for p in sig.parameters.values():
        if p.kind == p.VAR_KEYWORD:
            var = True
        elif p.kind in (p.POSITIONAL_OR_KEYWORD, p.KEYWORD_ONLY):
            names.append(p.name)
            if p.default is p.empty:
                required.append(p.name)
    return names, required, var
