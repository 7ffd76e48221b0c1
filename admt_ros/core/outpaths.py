"""Output paths checked before any work starts (one line naming the option, never a
traceback after a whole run): the path itself (a file where a directory is wanted, or the
other way round) and its first existing ancestor (a file in the way, not writable)."""
from __future__ import annotations

import os
from pathlib import Path


def check_output(option: str, path, kind: str = 'file') -> Path:
    """``kind``: 'file' (written, created with its missing parents), 'dir' (created with its
    parents; may exist as a directory). Raises ParameterError (one line) when it cannot be."""
    from .params import ParameterError
    p = Path(path)
    if str(path) == '':
        raise ParameterError(option, 'is empty (give a path)')
    if os.path.lexists(p):
        if kind == 'file' and p.is_dir():
            raise ParameterError(option, f'{p} is a directory (give a file name)')
        if kind == 'dir' and not p.is_dir():
            raise ParameterError(option, f'{p} exists and is not a directory')
        if kind == 'file' and not p.is_file():
            raise ParameterError(option, f'{p} exists and is not a regular file')
        where = p if kind == 'dir' else p.parent
    else:
        where = p.parent
    a = where
    while not os.path.lexists(a) and a != a.parent:
        a = a.parent
    if not a.is_dir():
        raise ParameterError(option, f'{a} is not a directory, so {p} cannot be created')
    if not os.access(a, os.W_OK | os.X_OK):
        raise ParameterError(option, f'{a} is not writable, so {p} cannot be written')
    return p
