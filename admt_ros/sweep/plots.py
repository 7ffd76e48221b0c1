"""`admt-ros sweep --plots`: every metric of a study against its swept parameters (PNG).

* one swept parameter: a line plot (a list-valued metric, e.g. a Poincare section, is drawn
  as points at each value: a bifurcation diagram);
* ``lines``: one line per value of that parameter;
* two swept parameters: a heat map (x, y), cell values written in when the grid is small;
* further parameters (``facet``, or the ones left over): one panel per value (up to 6).

The study's ``plots:`` field chooses x / y / lines / facet; axis texts come from its
``labels:``, else the parameter specs' units, else the names.
"""
from __future__ import annotations

import itertools
import json
import math
import re
import textwrap
from pathlib import Path

import numpy as np

from ..analysis.plots import plain_log_ticks, pyplot, save_png

MAX_PANELS = 6
MAX_LINES = 6


def fmt_value(v) -> str:
    if isinstance(v, list):
        if v and all(x == v[0] for x in v):
            return f'{fmt_value(v[0])} (all {len(v)})'
        t = json.dumps(v)
        return t if len(t) <= 24 else t[:21] + '...'
    if isinstance(v, float):
        return f'{v:g}'
    return str(v)


def value_text(study, name, v) -> str:
    """'running speed v = 20 m/s' from the label 'running speed v [m/s]' (legends, panel titles);
    a ``labels:`` entry 'name=value' (e.g. 'configuration=clearance: clearance only') spells out
    that value instead."""
    spelled = study.labels.get(f'{name}={fmt_value(v)}')
    if spelled:
        return str(spelled)
    lab = study.label(name)
    m = re.match(r'^(.*?)\s*\[([^\]]*)\]$', lab)
    if m and m.group(2) not in ('', '-', '1'):
        return f'{m.group(1)} = {fmt_value(v)} {m.group(2)}'
    return f'{m.group(1) if m else lab} = {fmt_value(v)}'


def quantity(study, name) -> str:
    """The label without its unit."""
    return re.sub(r'\s*\[[^\]]*\]$', '', study.label(name))


def _key(v):
    return json.dumps(v, sort_keys=True)


def _numeric(vals) -> bool:
    return all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in vals)


def _order(vals):
    uniq = {_key(v): v for v in vals}
    vs = list(uniq.values())
    if _numeric(vs):
        return sorted(vs)
    return vs


def _slug(name):
    return re.sub(r'[^A-Za-z0-9]+', '_', name).strip('_') or 'metric'


def layout(study, rows) -> dict:
    """x / y / lines / facet names for this study's results (plots: field, else from the data)."""
    cols = list(study.columns)
    varying = [c for c in cols if len({_key(r.get(c)) for r in rows}) > 1 and c != study.seed_param]
    p = dict(study.plots)
    used = {v for v in p.values() if v}
    rest = [c for c in varying if c not in used]
    if not p.get('x'):
        p['x'] = rest.pop(0) if rest else (cols[0] if cols else None)
    if not p.get('y') and not p.get('lines') and rest:
        p['y'] = rest.pop(0)
    facets = [p['facet']] if p.get('facet') else []
    facets += [c for c in rest if c not in facets]
    p['facets'] = facets
    return p


def _metric_kind(vals) -> str:
    vs = [v for v in vals if v is not None]
    if not vs:
        return 'empty'
    if any(isinstance(v, list) for v in vs):
        return 'points' if all(isinstance(v, list) and _numeric(v) for v in vs) else 'other'
    if all(isinstance(v, bool) for v in vs):
        return 'number'
    if _numeric(vs):
        return 'number'
    return 'other'


def plot_study(study, out_dir) -> tuple[list[str], list[str]]:
    """Write DIR/plots/<metric>.png for every plottable metric; returns (files, notes)."""
    from .results import read_csv
    out = Path(out_dir)
    _, rows = read_csv(out / 'results.csv')
    order = {c.id: c.index for c in study.cells()}
    # grid order: values that are not numbers (lists, names) keep the order the study gives them
    rows = sorted((r for r in rows if str(r.get('cell')) in order and r.get('status') == 'ok'),
                  key=lambda r: order[str(r['cell'])])
    notes: list[str] = []
    if not rows:
        return [], ['no finished cells to plot']
    lay = layout(study, rows)
    pdir = out / 'plots'
    pdir.mkdir(parents=True, exist_ok=True)
    plt = pyplot()
    files: list[str] = []
    x, y, lines, facets = lay['x'], lay.get('y'), lay.get('lines'), lay['facets']
    fvals = [_order([r.get(f) for r in rows]) for f in facets]
    combos = list(itertools.product(*fvals)) if facets else [()]
    if len(combos) > MAX_PANELS:
        notes.append(f'{len(combos)} panels ({", ".join(facets)}); drawing the first {MAX_PANELS}')
        combos = combos[:MAX_PANELS]
    for m in study.metrics:
        kind = _metric_kind([r.get(m) for r in rows])
        if kind in ('empty', 'other'):
            notes.append(f'{m}: not numeric, not drawn')
            continue
        n = len(combos)
        ncol = min(n, 3)
        nrow = math.ceil(n / ncol)
        heat = y is not None and kind == 'number'
        width = max(7.5, (4.0 if heat else 4.4) * ncol + (1.2 if heat else 0))
        fig, axes = plt.subplots(nrow, ncol, figsize=(width, 4.0 * nrow + 0.3), squeeze=False)
        norm = _heat_norm([r.get(m) for r in rows]) if heat else None
        logy = not heat and kind == 'number' and _log_scale([r.get(m) for r in rows])
        for ax in axes.flat[n:]:
            ax.set_visible(False)
        for ax, combo in zip(axes.flat, combos):
            sel = [r for r in rows if all(_key(r.get(f)) == _key(v) for f, v in zip(facets, combo))]
            title = ', '.join(value_text(study, f, v) for f, v in zip(facets, combo))
            if heat:
                im = _heat(ax, fig, sel, x, y, m, study, norm)
            else:
                _lines(ax, sel, x, lines if kind == 'number' else None, m, kind, study, notes, logy)
            if title:
                ax.set_title(title, fontsize=9)
        shown = [a for a in axes.flat if a.get_visible()]
        scale = ''
        if not heat and len(shown) > 1:
            if kind == 'number':     # one y scale: panels compare at a glance
                lo = min(a.get_ylim()[0] for a in shown)
                hi = max(a.get_ylim()[1] for a in shown)
                for a in shown:
                    a.set_ylim(lo, hi)
                scale = '; one y scale for every panel' + (' (log)' if logy else '')
            else:                    # bifurcation points: a collapsed set would vanish on a shared scale
                scale = '; each panel on its own y scale'
        if heat:
            cb = fig.colorbar(im, ax=[a for a in axes.flat if a.get_visible()], shrink=0.9)
            cb.set_label(study.label(m) + (', log scale' if norm.__class__.__name__ == 'LogNorm' else ''), fontsize=8)
        what = f'{study.label(m)} vs {study.label(x)}' + (f' and {study.label(y)}' if heat else '') + \
            (f', one line per {quantity(study, lines)}' if lines and not heat and kind == 'number' else '') + \
            ('; one colour scale for every panel' if heat and n > 1 else '') + scale
        fig.suptitle(textwrap.fill(f'Study {study.name}: {what}', int(width * 13)), fontsize=10)
        if heat:            # the shared colour bar: constrained layout (tight_layout cannot place it)
            fig.set_layout_engine('constrained')
        save_png(fig, pdir / f'{_slug(m)}.png', files, dpi=100)
    return files, notes


def _xpos(vals):
    """Positions on the x axis: the values if numeric, else category indices."""
    order = _order(vals)
    if _numeric(order):
        return (lambda v: v), None
    idx = {_key(v): i for i, v in enumerate(order)}
    return (lambda v: idx[_key(v)]), order


def _finite(vals):
    return np.array([float(v) for v in vals if v is not None and not isinstance(v, list)
                     and np.isfinite(float(v))])


def _log_scale(vals) -> bool:
    """A log axis for positive values spanning at least two decades (impacts 10 ... 2000)."""
    f = _finite(vals)
    return bool(f.size and np.all(f > 0) and f.max() >= 100 * f.min())


def _heat_norm(vals):
    """One colour scale for every panel of a metric: logarithmic over two decades or more."""
    from matplotlib.colors import LogNorm, Normalize
    f = _finite(vals)
    if not f.size:
        return Normalize()
    if np.all(f > 0) and f.max() >= 100 * f.min():
        return LogNorm(f.min(), f.max())
    return Normalize(f.min(), f.max() if f.max() > f.min() else f.min() + 1.0)


def _lines(ax, rows, x, lines, m, kind, study, notes, logy=False):
    pos, cats = _xpos([r.get(x) for r in rows])
    groups = _order([r.get(lines) for r in rows]) if lines else [None]
    if len(groups) > MAX_LINES:
        notes.append(f'{m}: {len(groups)} values of {lines}; drawing the first {MAX_LINES} lines')
        groups = groups[:MAX_LINES]
    for g in groups:
        sel = [r for r in rows if not lines or _key(r.get(lines)) == _key(g)]
        lab = value_text(study, lines, g) if lines else None
        if kind == 'points':
            xs = [pos(r[x]) for r in sel for _ in (r.get(m) or [])]
            ys = [p for r in sel for p in (r.get(m) or [])]
            ax.plot(xs, ys, 'k.', ms=2.5, label=lab or 'stroboscopic samples')
        else:
            pts = sorted((pos(r[x]), float(r[m])) for r in sel if r.get(m) is not None)
            if pts:
                ax.plot(*zip(*pts), 'o-', ms=3.5, lw=1.2, label=lab)
    if cats is not None:
        ax.set_xticks(range(len(cats)), [fmt_value(c) for c in cats], rotation=20, fontsize=8)
    ax.set_xlabel(study.label(x))
    ax.set_ylabel(study.label(m) + (', log scale' if logy else ''))
    if logy:
        ax.set_yscale('log')
        plain_log_ticks(ax)
    ax.grid(alpha=0.3)
    if lines or kind == 'points':
        ax.legend(fontsize=7)


def _heat(ax, fig, rows, x, y, m, study, norm):
    xs = _order([r.get(x) for r in rows])
    ys = _order([r.get(y) for r in rows])
    ix = {_key(v): i for i, v in enumerate(xs)}
    iy = {_key(v): i for i, v in enumerate(ys)}
    Z = np.full((len(ys), len(xs)), np.nan)
    for r in rows:
        v = r.get(m)
        if v is not None:
            Z[iy[_key(r[y])], ix[_key(r[x])]] = float(v)
    im = ax.imshow(Z, origin='lower', aspect='auto', cmap='viridis', norm=norm)
    ax.grid(False)
    ax.set_xticks(range(len(xs)), [fmt_value(v) for v in xs], fontsize=8)
    ax.set_yticks(range(len(ys)), [fmt_value(v) for v in ys], fontsize=8)
    ax.set_xlabel(study.label(x))
    ax.set_ylabel(study.label(y))
    if Z.size <= 64:
        for (i, j), v in np.ndenumerate(Z):
            if np.isfinite(v):
                ax.text(j, i, f'{v:.3g}', ha='center', va='center', fontsize=7,
                        color='white' if float(norm(v)) < 0.5 else 'black')
    return im
