"""Analysis report: tracking, effort and Sperling sections plus per-plant analyzers.

Report (JSON, stable keys; documented in docs/guide/bag.md)::

    {"bag": str, "problems": [str], "skipped_topics": {topic: type},
     "tracking":  [{"topic", "reference_topic", "kind": joint|task, "signal", "unit",
                    "n_samples", "alignment": exact|interpolated,
                    "mse", "rms", "max_abs", "settling_time"}],   # signal '*' = mean over the signals of one unit; '|e|' = task-space distance
     "gaps":      [{"topic", "n_samples", "period_s", "n_gaps", "missing_samples", "gap_fraction",
                    "largest_gap_s", "refused"}],                 # only streams with missing samples
     "effort":    [{"topic", "signal", "n_samples", "rms", "peak", "total_variation"}],
     "sperling":  [{"topic", "axis": vertical|lateral, "signal", "fs", "method", "band",
                    "ride_quality", "ride_comfort", "quality_label", "comfort_label",
                    "window_s", "windows": [...]}],
     <analyzer name>: whatever that analyzer returns}

Extending: append an ``Analyzer`` to ``ANALYZERS`` (also reachable as
``admt_ros.analysis.cli.ANALYZERS``). It runs when any topic matches its regex ``pattern``
and its return value is stored under ``report[name]`` (skipped when None).
"""
from __future__ import annotations

import json
import math
import re
from dataclasses import dataclass
from typing import Callable

import numpy as np

from . import sperling as sp
from .definitions import DEFAULT_SETTLING, Settling
from .fmt import num, table, text_table
from .tracking import IMU, JOINT_STATE, Series, SeriesStore, effort_metrics, gap_stats, tracking_metrics, \
    tracking_pairs


@dataclass
class Analyzer:
    name: str
    pattern: str                       # regex matched (re.search) against topic names
    func: Callable                     # func(store: SeriesStore, topics: list[str], options) -> obj


ANALYZERS: list[Analyzer] = []
SECTION_MARKDOWN: dict = {}            # analyzer name -> func(section) -> [Markdown lines] (default: generic tables)
SECTION_SUMMARY: dict = {}             # analyzer name -> func(section) -> [(quantity, value)] (default: its scalars)


def register(name: str, pattern: str):
    """Decorator: ``@register('fourbar', r'/fourbar/')`` on ``func(store, topics, options)``."""
    def deco(func):
        ANALYZERS.append(Analyzer(name, pattern, func))
        return func
    return deco


@dataclass
class Options:
    sperling_topics: tuple = ()        # empty: every Imu topic and matching named channels
    sperling_method: str = 'spectral'
    sperling_window_s: float = 5.0
    band: tuple = (0.5, 30.0)
    tracking_topics: tuple = ()        # empty: all pairs
    settling: Settling = DEFAULT_SETTLING
    max_gap_fraction: float = 0.05     # streams missing more samples than this are not resampled / interpolated


_VERTICAL = re.compile(r'(^|[_/])(vertical|az|acc_z|accel_z|a_z|z_acc)$', re.I)
_LATERAL = re.compile(r'(^|[_/])(lateral|ay|acc_y|accel_y|a_y|y_acc)$', re.I)


def uniform(t_s: np.ndarray, y: np.ndarray):
    """(fs, samples) on a uniform grid; resampled by linear interpolation when the stamps
    are not uniform to 1e-6 relative. Check :func:`tracking.gap_stats` first: this fills gaps."""
    t_s, idx = np.unique(t_s, return_index=True)
    y = y[idx]
    if len(t_s) < 2:
        return float('nan'), y
    d = np.diff(t_s)
    dt = float(np.median(d))
    if np.max(np.abs(d - dt)) <= 1e-6 * dt + 1e-12:
        return 1.0 / dt, y
    grid = np.arange(t_s[0], t_s[-1] + 0.5 * dt, dt)
    return 1.0 / dt, np.interp(grid, t_s, y)


def gaps_section(store: SeriesStore, opt: Options, problems: list) -> list[dict]:
    """Every stream with missing samples; those above ``opt.max_gap_fraction`` are refused
    for resampling (Sperling) and interpolation (tracking), with a problem line."""
    out = []
    for name, s in sorted(store.series.items()):
        g = gap_stats(s.t_ns)
        if not g['missing_samples']:
            continue
        g = {'topic': name, **g, 'refused': g['gap_fraction'] > opt.max_gap_fraction}
        out.append(g)
        problems.append(f"{name}: {g['n_gaps']} gaps, {g['missing_samples']} of {g['n_samples'] + g['missing_samples']} "
                        f"samples missing ({100 * g['gap_fraction']:.1f} %, largest {g['largest_gap_s']:.3g} s)"
                        + (f'; above {100 * opt.max_gap_fraction:g} %: not resampled or interpolated' if g['refused']
                           else '; filled by linear interpolation where resampled'))
    return out


def acceleration_channels(store: SeriesStore, topics=()):
    """[(topic, axis, signal, t_s, acc)] candidate Sperling inputs."""
    out = []
    for name, s in sorted(store.series.items()):
        if topics and name not in topics:
            continue
        a = s.array('position')
        if len(s) < 8 or a.size == 0:
            continue
        if s.type == IMU:
            out.append((name, 'vertical', 'z', s.t, a[:, 2]))
            out.append((name, 'lateral', 'y', s.t, a[:, 1]))
        elif s.type == JOINT_STATE and not name.endswith('/joint_states'):
            for j, lab in enumerate(s.labels):
                if j >= a.shape[1]:
                    break
                if _VERTICAL.search(lab):
                    out.append((name, 'vertical', lab, s.t, a[:, j]))
                elif _LATERAL.search(lab):
                    out.append((name, 'lateral', lab, s.t, a[:, j]))
    return out


def sperling_section(store: SeriesStore, opt: Options, problems: list, refused=()) -> list[dict]:
    out = []
    for topic, axis, sig, t, acc in acceleration_channels(store, opt.sperling_topics):
        if topic in refused:
            problems.append(f'{topic}: Sperling {axis} not computed: too many missing samples (see gaps)')
            continue
        ok = np.isfinite(acc)
        n_rec = int(ok.sum())
        fs, x = uniform(t[ok], acc[ok])
        if not np.isfinite(fs):
            problems.append(f'{topic}: too few samples for Sperling ({n_rec})')
            continue
        hi = min(opt.band[1], 0.5 * fs)
        if hi < opt.band[1]:
            problems.append(f'{topic}: sampled at {fs:g} Hz, Sperling band cut to '
                            f'{opt.band[0]:g}-{hi:g} Hz (Nyquist)')
        try:
            r = sp.sperling(x, fs, axis, method=opt.sperling_method, band=(opt.band[0], hi),
                            window_s=opt.sperling_window_s or None)
        except ValueError as exc:          # ParameterError: record too short for the band, ...
            problems.append(f'{topic}: Sperling {axis} not computed: {exc}')
            continue
        d = r.to_dict()
        d = {'topic': topic, 'axis': axis, 'signal': sig, **{k: v for k, v in d.items()
                                                             if k != 'axis'}}
        d['n_samples'] = n_rec                         # recorded, not the resampled grid
        d['n_resampled'] = int(len(x))
        out.append(d)
    return out


def build_report(store: SeriesStore, opt: Options | None = None, bag: str = '',
                 problems=None) -> dict:
    opt = opt or Options()
    problems = list(problems or [])
    rep = {'bag': str(bag), 'problems': problems, 'skipped_topics': dict(store.skipped),
           'tracking': [], 'effort': [], 'sperling': [], 'gaps': []}
    rep['gaps'] = gaps_section(store, opt, problems)
    refused = {g['topic'] for g in rep['gaps'] if g['refused']}
    pairs = tracking_pairs(store.series)
    if opt.tracking_topics:
        pairs = [p for p in pairs if p[0] in opt.tracking_topics]
    for st, rf, kind in pairs:
        entries = tracking_metrics(store.series[st], store.series[rf], kind, opt.settling)
        if entries and entries[0]['alignment'] == 'interpolated' and (st in refused or rf in refused):
            problems.append(f'{st}: tracking against {rf} not computed: the reference would be interpolated '
                            f'across gaps (see gaps)')
            continue
        rep['tracking'].extend(entries)
    for name, s in sorted(store.series.items()):
        if name.endswith('/effort_command'):
            rep['effort'].extend(effort_metrics(s))
    rep['sperling'] = sperling_section(store, opt, problems, refused)
    for a in ANALYZERS:
        rx = re.compile(a.pattern)
        topics = [n for n in sorted(store.series) if rx.search(n)]
        if not topics:
            continue
        try:
            res = a.func(store, topics, opt)
        except Exception as exc:      # noqa: BLE001 - one analyzer must not kill the report
            problems.append(f'analyzer {a.name}: {type(exc).__name__}: {exc}')
            continue
        if res is not None:
            rep[a.name] = res
    return rep


def _clean(o):
    if isinstance(o, dict):
        return {str(k): _clean(v) for k, v in o.items()}
    if isinstance(o, (list, tuple)):
        return [_clean(v) for v in o]
    if isinstance(o, np.ndarray):
        return _clean(o.tolist())
    if isinstance(o, (np.floating, float)):
        f = float(o)
        return f if math.isfinite(f) else None
    if isinstance(o, np.integer):
        return int(o)
    return o


def to_json(rep: dict) -> str:
    """JSON text; non-finite numbers become null (JSON has no NaN)."""
    return json.dumps(_clean(rep), indent=2)


def _unit(u):
    return f' [{u}]' if u else ''


def to_markdown(rep: dict) -> str:
    """The report as Markdown tables (cells escaped, numbers to 4 significant figures)."""
    lines = [f'# Analysis of `{rep.get("bag", "")}`', '']
    if rep.get('problems'):
        lines += ['## Problems', ''] + [f'- {p}' for p in rep['problems']] + ['']
    if rep.get('gaps'):
        lines += ['## Gaps', '']
        lines += table(['topic', 'recorded', 'missing', 'gaps', 'missing [%]', 'largest gap [s]', 'refused'],
                       [(g['topic'], g['n_samples'], g['missing_samples'], g['n_gaps'], 100 * g['gap_fraction'],
                         g['largest_gap_s'], 'yes' if g['refused'] else 'no') for g in rep['gaps']])
        lines.append('')
    if rep.get('tracking'):
        lines += ['## Tracking', '',
                  '`*`: mean over the signals of one unit; `|e|`: task-space position distance. '
                  'MSE in the unit squared, RMS and max abs in the unit.', '']
        lines += table(['topic', 'reference', 'signal', 'unit', 'MSE', 'RMS', 'max abs', 'settling time [s]', 'samples',
                        'alignment'],
                       [(e['topic'], e['reference_topic'], e['signal'], e.get('unit') or '?', e['mse'], e['rms'],
                         e['max_abs'], e['settling_time'], e['n_samples'], e['alignment']) for e in rep['tracking']])
        lines.append('')
    if rep.get('effort'):
        lines += ['## Effort', '']
        lines += table(['topic', 'signal', 'RMS', 'peak', 'total variation'],
                       [(e['topic'], e['signal'], e['rms'], e['peak'], e['total_variation']) for e in rep['effort']])
        lines.append('')
    if rep.get('sperling'):
        lines += ['## Sperling', '']
        lines += table(['topic', 'axis', 'fs [Hz]', 'samples', 'ride quality Wz', 'label', 'ride comfort Wz', 'label'],
                       [(e['topic'], e['axis'], e['fs'], e['n_samples'], e['ride_quality'], e['quality_label'],
                         e['ride_comfort'], e['comfort_label']) for e in rep['sperling']])
        lines.append('')
    for a in ANALYZERS:
        if a.name in rep:
            lines += [f'## {a.name}', ''] + SECTION_MARKDOWN.get(a.name, _section_markdown)(rep[a.name]) + ['']
    if rep.get('skipped_topics'):
        lines += ['Topics not analysed: ' + ', '.join(f'{k} ({v})' for k, v in rep['skipped_topics'].items()), '']
    return '\n'.join(lines)


# unit of a scalar from its key's suffix (the report's names carry their SI unit)
_SUFFIX_UNITS = (('_rad_s2', 'rad/s²'), ('_nm', 'N·m'), ('_n', 'N'), ('_m', 'm'), ('_hz', 'Hz'), ('_s', 's'))


def _quantity(key: str) -> str:
    for suf, u in _SUFFIX_UNITS:
        if key.endswith(suf):
            return f'{key[:-len(suf)].replace("_", " ")} [{u}]'
    return key.replace('_', ' ')


def section_scalars(sec) -> list[tuple]:
    """(quantity, value) rows of an analyzer's section: its scalars and flat mappings;
    lists are given as their length (the full lists are in --json / --markdown)."""
    if not isinstance(sec, dict):
        return [('value', sec)]
    rows = []
    for k, v in sec.items():
        if isinstance(v, dict) and all(not isinstance(x, (dict, list)) for x in v.values()):
            rows += [(f'{_quantity(k)}: {kk}', vv) for kk, vv in v.items()]
        elif isinstance(v, list):
            rows.append((f'{_quantity(k)} (entries)', len(v)))
        elif v is not None and not isinstance(v, dict):
            rows.append((_quantity(k), v))
    return rows


def summary_lines(rep: dict) -> list[str]:
    """What the analysis found, for the terminal: one table per section (tracking, effort,
    Sperling and every analyzer's section), numbers to 4 significant figures."""
    out = []
    if rep.get('tracking'):
        out += ['tracking (MSE in the unit squared; RMS, max abs in the unit):']
        out += text_table(['topic', 'signal', 'unit', 'MSE', 'RMS', 'max abs', 'settling [s]', 'samples'],
                          [(e['topic'], e['signal'], e.get('unit') or '?', e['mse'], e['rms'], e['max_abs'],
                            e['settling_time'], e['n_samples']) for e in rep['tracking']])
    if rep.get('effort'):
        out += ['effort (in the input\'s unit, N or N·m):']
        out += text_table(['topic', 'signal', 'RMS', 'peak', 'total variation'],
                          [(e['topic'], e['signal'], e['rms'], e['peak'], e['total_variation']) for e in rep['effort']])
    if rep.get('sperling'):
        out += ['sperling (ride index Wz):']
        out += text_table(['topic', 'axis', 'fs [Hz]', 'samples', 'quality Wz', 'label', 'comfort Wz', 'label'],
                          [(e['topic'], e['axis'], e['fs'], e['n_samples'], e['ride_quality'], e['quality_label'],
                            e['ride_comfort'], e['comfort_label']) for e in rep['sperling']])
    for a in ANALYZERS:
        if a.name in rep:
            rows = SECTION_SUMMARY.get(a.name, section_scalars)(rep[a.name])
            out += [f'{a.name}:'] + (text_table(['quantity', 'value'], rows) if rows else ['  (empty section)'])
    return out


def _section_markdown(sec) -> list[str]:
    """An analyzer's section: scalars as a quantity/value table, lists of dicts as tables."""
    if not isinstance(sec, dict):
        return [f'{num(sec) if isinstance(sec, (int, float)) else sec}']
    scal, tabs, out = [], [], []
    for k, v in sec.items():
        if isinstance(v, list) and v and all(isinstance(r, dict) for r in v):
            tabs.append((k, v))
        elif isinstance(v, dict) and all(not isinstance(x, (dict, list)) for x in v.values()):
            scal += [(f'{k}: {kk}', vv) for kk, vv in v.items()]
        elif not isinstance(v, (dict, list)):
            scal.append((k, v))
    if scal:
        out += table(['quantity', 'value'], scal)
    for k, rows in tabs:
        cols = list(rows[0])
        out += ['', f'**{k}** ({len(rows)})', ''] + table(cols, [[r.get(c) for c in cols] for r in rows])
    return out


__all__ = ['ANALYZERS', 'Analyzer', 'Options', 'Series', 'build_report', 'register', 'summary_lines', 'to_json',
           'to_markdown']
