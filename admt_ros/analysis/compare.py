"""Compare recorded runs (``admt-ros compare BAG_A BAG_B ...``): a side-by-side metrics table
and overlay / difference plots, for any plant (no ROS graph).

Every bag is analysed as ``admt-ros analyze`` does (:func:`admt_ros.analysis.cli.analyze`);
the metrics of each are flattened to ``{metric: value}`` and laid side by side with the ratio
to the first run; the plots overlay the signals the runs share (joint states, task outputs,
commanded efforts) and draw each run's difference from the first, interpolated onto the first
run's stamps.
"""
from __future__ import annotations

import re
from pathlib import Path

import numpy as np

from .fmt import num, table, text_table
from .report import ANALYZERS, SECTION_SUMMARY, section_scalars

MAX_PANELS = 8          # signals per figure: the ones that differ most between the runs


def metrics(rep: dict) -> dict:
    """{metric name: value} of one analysis report (numbers only, SI units in the names)."""
    out = {}
    for e in rep.get('tracking', []):
        u = e.get('unit') or '?'
        key = f"tracking {e['topic']} {e['signal']}" + (f' ({u})' if e['signal'] == '*' else '')   # '*': per unit
        out[f'{key} MSE [{u}²]'] = e['mse']
        out[f'{key} max abs [{u}]'] = e['max_abs']
        if e['signal'] in ('*', '|e|'):
            out[f'{key} settling [s]'] = e['settling_time']
    from .definitions import effort_unit
    for e in rep.get('effort', []):
        u = effort_unit(e['signal']) or '?'
        out[f"effort {e['topic']} {e['signal']} RMS [{u}]"] = e['rms']
        out[f"effort {e['topic']} {e['signal']} peak [{u}]"] = e['peak']
    for e in rep.get('sperling', []):
        out[f"sperling {e['topic']} {e['axis']} ride comfort Wz"] = e['ride_comfort']
        out[f"sperling {e['topic']} {e['axis']} ride quality Wz"] = e['ride_quality']
    for a in ANALYZERS:
        if a.name in rep:
            for q, v in SECTION_SUMMARY.get(a.name, section_scalars)(rep[a.name]):
                if isinstance(v, (int, float)) and not isinstance(v, bool):
                    out[f'{a.name}: {q}'] = v
    return out


def _ratio(a, b):
    try:
        a, b = float(a), float(b)
    except (TypeError, ValueError):
        return None
    if not (np.isfinite(a) and np.isfinite(b)) or a == 0:
        return None
    return b / a


def side_by_side(labels: list[str], reps: list[dict]) -> dict:
    """{'labels', 'rows': [{'metric', 'values': [...], 'ratio_to_first': [...]}]} over the
    metrics any run has (a run without one gets None)."""
    ms = [metrics(r) for r in reps]
    names = list(dict.fromkeys(k for m in ms for k in m))
    rows = []
    for k in names:
        vals = [m.get(k) for m in ms]
        rows.append({'metric': k, 'values': vals, 'ratio_to_first': [_ratio(vals[0], v) for v in vals[1:]]})
    return {'labels': list(labels), 'rows': rows}


def _headers(labels):
    return ['metric'] + list(labels) + [f'{b} / {labels[0]}' for b in labels[1:]]


def _cells(r):
    return [r['metric']] + [('-' if v is None else v) for v in r['values']] + \
        [('-' if v is None else v) for v in r['ratio_to_first']]


def text_lines(cmp: dict) -> list[str]:
    return text_table(_headers(cmp['labels']), [_cells(r) for r in cmp['rows']])


def markdown(cmp: dict, bags: list[str], files: list[str] = ()) -> str:
    lines = ['# Comparison of ' + ', '.join(f'`{b}`' for b in bags), '',
             'Metrics of each run (as `admt-ros analyze` computes them) and their ratio to the first run.', '']
    lines += table(_headers(cmp['labels']), [_cells(r) for r in cmp['rows']])
    if files:
        lines += ['', 'Plots: ' + ', '.join(f'`{Path(f).name}`' for f in files)]
    return '\n'.join(lines) + '\n'


# ----------------------------------------------------------------------------- plots
def _signals(store):
    """{topic: (field, t [s], (N, k) values, labels)} of the signals worth overlaying."""
    out = {}
    for name, s in sorted(store.series.items()):
        if not len(s) or name.endswith(('/markers', '/diagnostics', '/clock')):
            continue
        fld = 'effort' if name.endswith('/effort_command') else 'position'
        a = s.array(fld)
        if a.size == 0 or a.ndim != 2 or a.shape[1] == 0:
            continue
        labels = [s.labels[j] if j < len(s.labels) else f'{fld}[{j}]' for j in range(a.shape[1])]
        out[name] = (fld, s.t, a, labels)
    return out


def _slug(topic):
    return re.sub(r'[^A-Za-z0-9]+', '_', topic).strip('_') or 'root'


def _unit(topic, fld, label):
    from .definitions import effort_unit, joint_unit
    return effort_unit(label) if fld == 'effort' else joint_unit(label)


def plot(labels: list[str], stores: list, outdir, notes: list | None = None) -> list[str]:
    """One PNG per topic every run has: left, each run's signal (first run solid, the others
    dashed, one colour per run, the same in every panel); right, run minus the first run on
    the first run's stamps. Topics with more than MAX_PANELS signals show the ones that differ
    most (the title says how many of how many)."""
    from .plots import pyplot, save_png, unit_label
    plt = pyplot()
    out = Path(outdir)
    out.mkdir(parents=True, exist_ok=True)
    sigs = [_signals(s) for s in stores]
    common = [t for t in sigs[0] if all(t in s for s in sigs[1:])]
    files: list[str] = []
    identical: list[str] = []
    skipped = sorted(set().union(*[set(s) for s in sigs]) - set(common))
    if skipped and notes is not None:
        notes.append(f'not in every run, not plotted: {", ".join(skipped)}')
    for topic in common:
        fld, t0, a0, lab0 = sigs[0][topic]
        cols = [j for j, n in enumerate(lab0) if all(n in s[topic][3] for s in sigs[1:])]
        if not cols or len(t0) < 2:
            continue
        diffs = []          # per run (after the first): (N0, len(cols)) on the first run's stamps
        for s in sigs[1:]:
            _, t, a, lab = s[topic]
            d = np.full((len(t0), len(cols)), np.nan)
            for k, j in enumerate(cols):
                jj = lab.index(lab0[j])
                ok = np.isfinite(a[:, jj])
                if ok.sum() >= 2:
                    inside = (t0 >= t[ok][0]) & (t0 <= t[ok][-1])
                    d[inside, k] = np.interp(t0[inside], t[ok], a[ok, jj]) - a0[inside, j]
            diffs.append(d)
        with np.errstate(all='ignore'):
            score = np.nanmax(np.abs(np.stack(diffs)), axis=(0, 1)) if diffs else np.zeros(len(cols))
        score = np.nan_to_num(score, nan=-1.0)
        if np.all(score == 0.0):
            identical.append(topic)
            continue
        same = [lab0[cols[k]] for k in range(len(cols)) if score[k] == 0.0]
        moved = [k for k in range(len(cols)) if score[k] != 0.0]
        order = sorted(sorted(moved, key=lambda k: -score[k])[:MAX_PANELS])
        fig, axes = plt.subplots(len(order), 2, figsize=(11, 1.7 * len(order) + 1.2), sharex=True, squeeze=False,
                                 layout='constrained')
        for row, k in enumerate(order):
            j = cols[k]
            name = lab0[j]
            u = _unit(topic, fld, name)
            ax, axd = axes[row]
            for r, s in enumerate(sigs):
                _, t, a, lab = s[topic]
                ax.plot(t, a[:, lab.index(name)], color=f'C{r}', ls='-' if r == 0 else '--',
                        lw=1.0 if r == 0 else 0.9, label=labels[r])
            for r, d in enumerate(diffs, start=1):
                axd.plot(t0, d[:, k], color=f'C{r}', lw=0.9, label=f'{labels[r]} - {labels[0]}')
            axd.axhline(0.0, color='0.5', lw=0.6)
            q = ('commanded ' if fld == 'effort' else '') + name
            ax.set_ylabel(unit_label(q, u))
            axd.set_ylabel(unit_label(f'difference of {name}', u))
            if row == 0:
                hs, ls = ax.get_legend_handles_labels()
                hd, ld = axd.get_legend_handles_labels()
        for ax in axes[-1]:
            ax.set_xlabel('t [s]')
        fig.legend(hs + hd, ls + ld, loc='outside lower center', ncol=len(hs) + len(hd))    # off the data
        shown = (f'the {len(order)} of {len(cols)} signals that differ most' if len(order) < len(moved)
                 else f'{len(order)} signals')
        if same:
            shown += f'; identical in every run: {", ".join(same[:6])}{" ..." if len(same) > 6 else ""}'

        fig.suptitle(f'{topic}: {" vs ".join(labels)} ({shown})\nleft: each run (first solid, others dashed); '
                     f'right: run minus {labels[0]} on its stamps')
        save_png(fig, out / f'compare_{_slug(topic)}.png', files)
    if identical and notes is not None:
        notes.append(f'identical in every run, not plotted: {", ".join(identical)}')
    return files


def default_labels(bags) -> list[str]:
    """Short distinct labels: the bag folder names (with their parent where two coincide)."""
    base = [Path(b).name or str(b) for b in bags]
    names = base
    if len(set(names)) < len(names):
        names = [f'{Path(b).parent.name}/{Path(b).name}' for b in bags]
    if len(set(names)) < len(names):
        names = [f'{n} ({i + 1})' for i, n in enumerate(base)]
    return names


__all__ = ['default_labels', 'markdown', 'metrics', 'plot', 'side_by_side', 'text_lines', 'num']
