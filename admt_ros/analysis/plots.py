"""PNG plots of an analysis (matplotlib, Agg backend)."""
from __future__ import annotations

import re
from pathlib import Path

import numpy as np

from . import sperling as sp
from .report import Options, acceleration_channels, uniform
from .tracking import tracking_pairs


STYLE = {
    'figure.dpi': 100, 'savefig.dpi': 100, 'font.size': 9, 'axes.titlesize': 10, 'axes.labelsize': 9,
    'legend.fontsize': 8, 'xtick.labelsize': 8, 'ytick.labelsize': 8, 'lines.linewidth': 1.0,
    'axes.grid': True, 'grid.alpha': 0.3, 'figure.titlesize': 11,
}
MAX_LINES = 6          # lines per axis (docs/figures.md)


def pyplot():
    """matplotlib.pyplot on the Agg backend with the package's style (docs/figures.md)."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    plt.rcParams.update(STYLE)
    return plt


def save_png(fig, path, files: list, dpi: int = 100) -> str:
    """Lay out (tight, unless the figure uses the constrained layout), write and close a figure;
    append its path (as str) to ``files``."""
    import matplotlib.pyplot as plt
    from matplotlib.layout_engine import ConstrainedLayoutEngine
    if not isinstance(fig.get_layout_engine(), ConstrainedLayoutEngine):     # constrained: already laid out
        fig.tight_layout()
    fig.savefig(path, dpi=dpi)
    plt.close(fig)
    files.append(str(path))
    return str(path)


def plain_log_ticks(ax, axis: str = 'y') -> None:
    """Tick labels of a log axis as plain numbers (0.2, 0.5, 1, 2, 5, 10, ...), not 2x10^-1."""
    import math
    from matplotlib.ticker import FuncFormatter

    def minor(v, _):
        return f'{v:g}' if v > 0 and round(v / 10 ** math.floor(math.log10(v))) in (2, 3, 5) else ''
    a = ax.yaxis if axis == 'y' else ax.xaxis
    a.set_major_formatter(FuncFormatter(lambda v, _: f'{v:g}'))
    a.set_minor_formatter(FuncFormatter(minor))


def chattering(y, ratio: float = 50.0) -> bool:
    """Whether a signal switches so fast that a line plot is a solid band: its total variation
    exceeds ``ratio`` times its range (a smooth signal has a few ranges)."""
    y = np.asarray(y, float)
    y = y[np.isfinite(y)]
    if y.size < 3:
        return False
    span = float(np.ptp(y))
    return span > 0 and float(np.sum(np.abs(np.diff(y)))) > ratio * span


def envelope(t, y, bins: int = 400):
    """(t_centre, min, max, mean) of y over up to ``bins`` equal time bins (t ascending): a
    chattering signal drawn as the band it fills and the mean it acts with."""
    t = np.asarray(t, float)
    y = np.asarray(y, float)
    n = max(1, min(bins, len(t) // 2))
    edges = np.linspace(t[0], t[-1], n + 1)
    k = np.clip(np.searchsorted(edges, t, side='right') - 1, 0, n - 1)
    starts = np.searchsorted(k, np.arange(n))
    full = np.flatnonzero(np.bincount(k, minlength=n) > 0)
    st = starts[full]
    lo = np.minimum.reduceat(y, st)
    hi = np.maximum.reduceat(y, st)
    mean = np.add.reduceat(y, st) / np.diff(np.append(st, len(y)))
    return 0.5 * (edges[full] + edges[full + 1]), lo, hi, mean


def unit_label(quantity: str, unit: str) -> str:
    """'quantity [unit]' ('[?]' for an unknown unit, '[-]' for a dimensionless one)."""
    return f'{quantity} [{unit if unit else "?"}]'


def body_of(name: str) -> str:
    """The body a signal belongs to: 'carbody_roll' -> 'carbody', 's3' -> 's', 'slider_2' -> 'slider'."""
    import re as _re
    n = str(name)
    if n in ('x', 'y', 'z'):
        return 'position'
    if n in ('roll', 'pitch', 'yaw'):
        return 'orientation'
    if '_' in n:
        return n.rsplit('_', 1)[0]
    return _re.sub(r'\d+$', '', n) or n


def panel_groups(names, per_panel: int = 3) -> list[tuple[str, str, list[int]]]:
    """[(title, unit, [index...])]: one panel per body and unit, at most ``per_panel`` signals
    (each signal may draw two lines: actual and reference); a body with more signals is split
    into panels of nearly equal size (4 -> 2 + 2, not 3 + 1)."""
    from .definitions import joint_unit
    groups: dict = {}
    for i, n in enumerate(names):
        groups.setdefault((body_of(n), joint_unit(n)), []).append(i)
    out = []
    for (body, unit), idx in groups.items():
        parts = -(-len(idx) // per_panel)
        size = -(-len(idx) // parts)
        for k in range(0, len(idx), size):
            chunk = idx[k:k + size]
            part = f' ({k // size + 1})' if parts > 1 else ''
            out.append((f'{body}{part}', unit, chunk))
    return out


QUANTITY = {'m': 'position', 'rad': 'angle', 'N': 'force', 'N m': 'torque'}


def panel_label(body: str, unit: str, names) -> str:
    """y-axis text of a panel of signals: 'slider position', 'carbody angle', or the signal
    names themselves where the body is only their common prefix ('s1, s2', 'theta1, theta2')."""
    body = re.sub(r' \(\d+\)$', '', body)
    names = [str(n) for n in names]
    if body in ('position', 'orientation'):
        return body
    if all(re.fullmatch(re.escape(body) + r'\d+', n) for n in names):
        return ', '.join(names)
    q = QUANTITY.get(unit, '')
    return f'{body} {q}'.strip()


def _slug(topic):
    return re.sub(r'[^A-Za-z0-9]+', '_', topic).strip('_') or 'root'


def fuzzy_sets_figure(law, title: str = ''):
    """The input and output membership functions of a shipped ``MamdaniFuzzy`` law (prr3 paper
    Fig. 4), on the normalised universes, with the physical scale of the first joint's gains and
    the rule table. Returns the figure."""
    from ..control.fuzzy import RULES
    plt = pyplot()
    eng = law.engine
    x = np.linspace(-1.2, 1.2, 481)
    labels_in = ['-2', '-1', '0', '+1', '+2']
    fig, axes = plt.subplots(1, 3, figsize=(13, 4.2), gridspec_kw={'width_ratios': [1, 1, 0.8]})
    cmap = plt.cm.viridis
    for k, (c, lab) in enumerate(zip(eng.c_in, labels_in)):
        col = cmap(k / 4 * 0.8)
        axes[0].plot(x, np.exp(-((x - c) ** 2) / (2 * eng.sigma_in ** 2)), color=col, lw=1.4)
        axes[0].text(c, 1.03, lab, ha='center', va='bottom', fontsize=9, color=col, fontweight='bold')
    axes[0].set_xlabel('normalised input x = clip(k_e e) or clip(k_de de/dt) [-]')
    axes[0].set_ylabel('membership μ [-]')
    ke, kde = float(law.ke[0]), float(law.kde[0])
    axes[0].set_title(f'Inputs e and de/dt: 5 Gaussian sets, σ = {eng.sigma_in:.3g}\n'
                      f'(x = 1 at e = {1 / ke:.3g} m, de/dt = {1 / kde:.3g} m/s; grey: clipped)')
    axes[0].axvspan(-1.2, -1, color='0.92')
    axes[0].axvspan(1, 1.2, color='0.92')
    for k, c in enumerate(eng.c_out):
        col = cmap(k / 8 * 0.8)
        axes[1].plot(eng.y, eng.mu_out[k], color=col, lw=1.2)
        axes[1].text(c, 1.03, f'{k - 4:+d}' if k != 4 else '0', ha='center', va='bottom', fontsize=8, color=col,
                     fontweight='bold')
    axes[1].set_xlabel(f'normalised output [-] (x {float(law.ku[0]):g} N at 1)')
    axes[1].set_ylabel('membership μ [-]')
    axes[1].set_title(f'Output force: 9 Gaussian sets, σ = {eng.sigma_out:.3g}\n'
                      f'(sampled on {len(eng.y)} points, centroid defuzzification; labels at the peaks)')
    axes[1].set_ylim(0, 1.15)
    axes[0].set_ylim(0, 1.15)
    ax = axes[2]
    ax.imshow((RULES + 4) / 8 * 0.8, cmap=cmap, vmin=0, vmax=1)
    for i in range(5):
        for j in range(5):
            ax.text(j, i, f'{RULES[i, j]:+d}' if RULES[i, j] else '0', ha='center', va='center', fontsize=9,
                    color='white' if RULES[i, j] < 1 else 'black')
    ax.set_xticks(range(5), labels_in)
    ax.set_yticks(range(5), labels_in)
    ax.set_xlabel('de/dt label')
    ax.set_ylabel('e label')
    ax.set_title('Rules (Table 2): output label\n(colours as the output sets)')
    ax.grid(False)
    fig.suptitle(title or 'Mamdani fuzzy controller: membership functions and rules (prr3 paper Fig. 4)')
    return fig


def _tracking_figure(plt, title, t, a, b, e, names):
    """Actual and reference (left) beside the error (right), one row per body and unit; with a
    constant reference (a set point) the error column would repeat the left one shifted, so
    the panels are laid out two per row, actual against the dashed set point."""
    groups = panel_groups(names)
    constant = bool(len(b)) and bool(np.all(np.ptp(b, axis=0) <= 1e-12 * (1.0 + np.abs(b[0]))))
    if constant and len(groups) > 1:
        nrow = -(-len(groups) // 2)
        fig, axes = plt.subplots(nrow, 2, figsize=(11, max(3.6, 1.9 * nrow + 1.0)), sharex=True, squeeze=False,
                                 layout='constrained')
        cells = [(ax, None) for ax in axes.flat]
        for ax in axes.flat[len(groups):]:
            ax.set_visible(False)
        what = 'actual (solid) against the constant reference (dashed): the error is the distance between them'
    else:
        fig, axes = plt.subplots(len(groups), 2, figsize=(11, max(3.6, 1.9 * len(groups) + 1.0)), sharex=True,
                                 squeeze=False, layout='constrained')
        cells = [tuple(row) for row in axes]
        what = 'left: actual (solid) and reference (dashed); right: error = actual - reference'
    for (ax, ax_e), (body, unit, idx) in zip(cells, groups):
        lab = panel_label(body, unit, [names[j] for j in idx])
        for j in idx:
            line, = ax.plot(t, a[:, j], label=names[j])
            ax.plot(t, b[:, j], '--', color=line.get_color(), lw=0.9)
            if ax_e is not None:
                ax_e.plot(t, e[:, j], color=line.get_color(), label=names[j])
        ax.set_ylabel(unit_label(lab, unit))
        if ax_e is not None:
            ax_e.set_ylabel(unit_label(f'error of {lab}', unit))
        ax.legend(loc='best', ncol=len(idx))
    shown = [ax for ax in axes.flat if ax.get_visible()]
    for ax in shown[-2:]:
        ax.set_xlabel('t [s]')
        ax.xaxis.set_tick_params(labelbottom=True)
    fig.suptitle(f'{title}\n{what}; one panel per body and unit')
    return fig


def make_plots(store, rep: dict, outdir, opt: Options | None = None, notes: list | None = None) -> list[str]:
    """Tracking, effort and Sperling figures of an analysed store; plant analyzers with a
    ``PLOTTERS`` entry add theirs (e.g. the four-bar). A figure the data cannot support is left
    out with a line appended to ``notes`` (when given)."""
    from .definitions import effort_unit
    from .fmt import num
    from .tracking import tracking_errors
    opt = opt or Options()
    plt = pyplot()
    out = Path(outdir)
    out.mkdir(parents=True, exist_ok=True)
    files = []
    for st, rf, kind in tracking_pairs(store.series):
        got = tracking_errors(store.series[st], store.series[rf], kind)
        if got is None:
            continue
        t, a, b, e, names, _ = got
        fig = _tracking_figure(plt, f'Tracking: {st} against {rf}', t, a, b, e, names)
        save_png(fig, out / f'tracking_{_slug(st)}.png', files)
    for name, s in sorted(store.series.items()):
        if not name.endswith('/effort_command'):
            continue
        u = s.array('effort')
        if u.size == 0:
            continue
        labels = [s.labels[j] if j < len(s.labels) else str(j) for j in range(u.shape[1])]
        units = {}
        for j, n in enumerate(labels):
            units.setdefault(effort_unit(n), []).append(j)
        panels = [(unit, idx[k:k + MAX_LINES]) for unit, idx in units.items() for k in range(0, len(idx), MAX_LINES)]
        fig, axes = plt.subplots(len(panels), 1, figsize=(9, 2.4 * len(panels) + 0.8), sharex=True, squeeze=False)
        for ax, (unit, idx) in zip(axes[:, 0], panels):
            for j in idx:
                ax.plot(s.t, u[:, j], lw=0.9, label=labels[j])
            ax.set_ylabel(unit_label(f'commanded {QUANTITY.get(unit, "effort")}', unit))
            ax.legend(loc='best', ncol=len(idx))
        axes[-1, 0].set_xlabel('t [s]')
        fig.suptitle(f'Commanded efforts on {name}, one panel per unit')
        save_png(fig, out / f'effort_{_slug(name)}.png', files)
    refused = {g['topic'] for g in rep.get('gaps', []) if g.get('refused')}
    for topic, axis, sig, t, acc in acceleration_channels(store, opt.sperling_topics):
        if topic in refused:
            continue
        ok = np.isfinite(acc)
        fs, x = uniform(t[ok], acc[ok])
        if not np.isfinite(fs) or len(x) < 8:
            continue
        f, a = sp.amplitude_spectrum(x, fs)
        fig, ax = plt.subplots(2, 1, figsize=(9, 6.5))
        ax[0].plot(np.arange(len(x)) / fs + t[ok][0], x, lw=0.7)
        ax[0].set_xlabel('t [s]')
        ax[0].set_ylabel(f'{axis} acceleration [m/s²]')
        wz = next((e for e in rep.get('sperling', []) if e.get('topic') == topic and e.get('axis') == axis), None)
        wz_text = (f': ride quality Wz = {num(wz["ride_quality"])}, ride comfort Wz = {num(wz["ride_comfort"])}'
                   if wz and wz.get('ride_quality') is not None else '')
        ax[0].set_title(f'{axis.capitalize()} acceleration on {topic} (signal {sig}), {fs:g} Hz{wz_text}')
        band = (f >= 0.1) & (f <= min(50.0, fs / 2))
        ax[1].semilogx(f[band], a[band], lw=0.7, color='C0', label='peak amplitude (left axis)')
        ax2 = ax[1].twinx()
        ff = np.logspace(np.log10(0.5), np.log10(30), 200)
        ax2.semilogx(ff, sp.weighting(ff, axis, 'quality'), 'k--', lw=1, label='B(f), ride quality (Eq. 3)')
        ax2.semilogx(ff, sp.weighting(ff, axis, 'comfort'), 'r--', lw=1, label=f'B(f), ride comfort {axis} (Eq. 4)')
        ax2.set_ylabel('weighting B(f) [-]')
        ax2.grid(False)
        ax[1].set_xlabel('f [Hz]')
        ax[1].set_ylabel('peak amplitude [cm/s²]')
        ax[1].axvspan(opt.band[0], min(opt.band[1], fs / 2), color='0.92', zorder=-1)
        ax[1].set_title(f'Amplitude spectrum and Sperling weightings (shaded: evaluated band '
                        f'{opt.band[0]:g}-{min(opt.band[1], fs / 2):g} Hz)')
        h1, l1 = ax[1].get_legend_handles_labels()
        h2, l2 = ax2.get_legend_handles_labels()
        ax2.legend(h1 + h2, l1 + l2, loc='upper right')
        save_png(fig, out / f'sperling_{_slug(topic)}_{axis}.png', files)
    for name, plot in PLOTTERS.items():
        if name in rep:
            files += plot(store, rep, out, notes if notes is not None else [])
    return files


# plant sections that draw figures: name -> func(store, rep, outdir, notes) -> [paths]
PLOTTERS: dict = {}
