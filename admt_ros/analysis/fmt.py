"""Numbers and Markdown tables for the reports (`analyze --markdown`, reproduction tables).

* :func:`num` prints a number to ``sig`` significant figures (default 4): 0.34500000000000003
  -> ``0.345``, 1234567 -> ``1.235e+06``; integers stay integers; None / NaN -> ``—``,
  inf -> ``inf``.
* :func:`cell` escapes what would break a Markdown table cell (``|``, newlines).
* :func:`table` builds a table whose every row has exactly as many cells as the header.
* :func:`round_floats` rounds every float in a JSON-able structure to ``sig`` significant
  figures (printed summaries; the JSON reports keep full precision).
"""
from __future__ import annotations

import math

import numpy as np


def num(v, sig: int = 4) -> str:
    if v is None:
        return '—'
    if isinstance(v, (bool, np.bool_)):
        return str(bool(v)).lower()
    if isinstance(v, (int, np.integer)):
        return str(int(v))
    try:
        f = float(v)
    except (TypeError, ValueError):
        return str(v)
    if math.isnan(f):
        return '—'
    if math.isinf(f):
        return 'inf' if f > 0 else '-inf'
    if f == 0:
        return '0'
    return f'{f:.{sig}g}'


def cell(v, sig: int = 4) -> str:
    s = num(v, sig) if isinstance(v, (int, float, np.integer, np.floating)) or v is None else str(v)
    return s.replace('\\', '\\\\').replace('|', '\\|').replace('\r', ' ').replace('\n', ' ')


def table(header, rows, sig: int = 4) -> list[str]:
    """Markdown lines of a table; every row is padded/checked to the header's width."""
    header = [cell(h) for h in header]
    out = ['| ' + ' | '.join(header) + ' |', '|' + '---|' * len(header)]
    for r in rows:
        r = list(r)
        if len(r) != len(header):
            raise ValueError(f'table row has {len(r)} cells, header {len(header)}: {r!r}')
        out.append('| ' + ' | '.join(cell(v, sig) for v in r) + ' |')
    return out


def text_table(header, rows, sig: int = 4, indent: str = '  ') -> list[str]:
    """Plain-text lines of a table for the terminal: columns aligned, numbers to ``sig`` figures."""
    cells = [[str(h) for h in header]] + [[num(v, sig) if isinstance(v, (int, float)) and not isinstance(v, bool)
                                           else str(v) for v in r] for r in rows]
    w = [max(len(r[i]) for r in cells) for i in range(len(header))]
    out = [indent + '  '.join(c.ljust(w[i]) for i, c in enumerate(r)).rstrip() for r in cells]
    out.insert(1, indent + '  '.join('-' * x for x in w))
    return out


def round_floats(o, sig: int = 6):
    if isinstance(o, dict):
        return {k: round_floats(v, sig) for k, v in o.items()}
    if isinstance(o, (list, tuple)):
        return [round_floats(v, sig) for v in o]
    if isinstance(o, (float, np.floating)) and math.isfinite(float(o)) and float(o) != 0:
        f = float(o)
        return float(f'{f:.{sig}g}')
    return o


def split_cells(line: str) -> list[str]:
    """Cells of a Markdown table row, honouring ``\\|`` escapes (for tests and readers)."""
    s = line.strip()
    if s.startswith('|'):
        s = s[1:]
    if s.endswith('|') and not s.endswith('\\|'):
        s = s[:-1]
    cells, cur, i = [], '', 0
    while i < len(s):
        c = s[i]
        if c == '\\' and i + 1 < len(s):
            cur += s[i:i + 2]
            i += 2
            continue
        if c == '|':
            cells.append(cur.strip())
            cur = ''
        else:
            cur += c
        i += 1
    cells.append(cur.strip())
    return cells


def check_tables(text: str) -> list[tuple[int, int, int]]:
    """[(line number, header cells, row cells)] of every malformed row of every table in text."""
    bad, width = [], None
    lines = text.splitlines()
    for i, ln in enumerate(lines):
        if not ln.lstrip().startswith('|'):
            width = None
            continue
        n = len(split_cells(ln))
        if width is None:
            width = n
        elif n != width:
            bad.append((i + 1, width, n))
    return bad
