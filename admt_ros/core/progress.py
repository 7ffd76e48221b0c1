"""Progress bars for long sweeps and reproduction runs (tqdm on stderr)."""
from __future__ import annotations

import sys


def progress_bar(total: int, desc: str, enabled: bool = True):
    from tqdm import tqdm
    return tqdm(total=total, disable=not enabled, desc=desc, file=sys.stderr)
