"""PNG plots of an analysis (matplotlib, Agg backend)."""
from __future__ import annotations

import re
from pathlib import Path

import numpy as np

from . import sperling as sp
from .report import Options, acceleration_channels, uniform
from .tracking import align, tracking_pairs


def pyplot():
    """matplotlib.pyplot on the Agg backend (PNG files, no display needed)."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    return plt





def save_png(fig, path, files: list, dpi: int = 90) -> str:
    """Lay out, write and close a figure; append its path (as str) to ``files``."""
    import matplotlib.pyplot as plt
    fig.tight_layout()
    fig.savefig(path, dpi=dpi)
    plt.close(fig)
    files.append(str(path))
    return str(path)


def _slug(topic):
    return re.sub(r'[^A-Za-z0-9]+', '_', topic).strip('_') or 'root'


def make_plots(store, rep: dict, outdir, opt: Options | None = None) -> list[str]:
    opt = opt or Options()
    plt = pyplot()
    out = Path(outdir)
    out.mkdir(parents=True, exist_ok=True)
    files = []
    for st, rf, kind in tracking_pairs(store.series):
        s, r = store.series[st], store.series[rf]
        ya, yb = s.array('position'), r.array('position')
        la, lb = list(s.labels), list(r.labels)
        if kind == 'joint' and la and lb:
            cols = [(la.index(n), lb.index(n), n) for n in lb if n in la]
        else:
            k = min(ya.shape[1], yb.shape[1]) if ya.ndim == 2 and yb.ndim == 2 else 0
            cols = [(j, j, la[j] if j < len(la) else str(j)) for j in range(k)]
        if not cols:
            continue
        t, a, b, _ = align(s.t_ns, ya[:, [c[0] for c in cols]], r.t_ns, yb[:, [c[1] for c in cols]])
        if not len(t):
            continue
        fig, ax = plt.subplots(2, 1, figsize=(8, 6), sharex=True)
        for j, (_, _, n) in enumerate(cols):
            line, = ax[0].plot(t, a[:, j], label=f'{n}')
            ax[0].plot(t, b[:, j], '--', color=line.get_color(), lw=1)
            ax[1].plot(t, a[:, j] - b[:, j], label=n)
        ax[0].set_ylabel('state (solid), reference (dashed)')
        ax[1].set_ylabel('error')
        ax[1].set_xlabel('t [s]')
        ax[0].legend(fontsize=7, ncol=4)
        ax[0].set_title(f'{st} vs {rf}')
        save_png(fig, out / f'tracking_{_slug(st)}.png', files, dpi=90)
    for name, s in sorted(store.series.items()):
        if not name.endswith('/effort_command'):
            continue
        u = s.array('effort')
        if u.size == 0:
            continue
        fig, ax = plt.subplots(figsize=(8, 3.5))
        for j in range(u.shape[1]):
            ax.plot(s.t, u[:, j], lw=1, label=s.labels[j] if j < len(s.labels) else str(j))
        ax.set_xlabel('t [s]')
        ax.set_ylabel('effort')
        ax.set_title(name)
        ax.legend(fontsize=7, ncol=4)
        save_png(fig, out / f'effort_{_slug(name)}.png', files, dpi=90)
    for topic, axis, sig, t, acc in acceleration_channels(store, opt.sperling_topics):
        ok = np.isfinite(acc)
        fs, x = uniform(t[ok], acc[ok])
        if not np.isfinite(fs) or len(x) < 8:
            continue
        f, a = sp.amplitude_spectrum(x, fs)
        fig, ax = plt.subplots(2, 1, figsize=(8, 6))
        ax[0].plot(np.arange(len(x)) / fs, x, lw=0.8)
        ax[0].set_xlabel('t [s]')
        ax[0].set_ylabel(f'{axis} acc [m/s²]')
        ax[0].set_title(f'{topic} ({sig})')
        band = (f >= 0.1) & (f <= min(50.0, fs / 2))
        ax[1].semilogx(f[band], a[band], lw=0.8, label='peak amplitude [cm/s²]')
        ax2 = ax[1].twinx()
        ff = np.logspace(np.log10(0.5), np.log10(30), 200)
        ax2.semilogx(ff, sp.weighting(ff, axis, 'quality'), 'k--', lw=1, label='B quality (Eq. 3)')
        ax2.semilogx(ff, sp.weighting(ff, axis, 'comfort'), 'r--', lw=1, label=f'B comfort {axis} (Eq. 4)')
        ax2.set_ylabel('B(f)')
        ax[1].set_xlabel('f [Hz]')
        ax[1].set_ylabel('peak amplitude [cm/s²]')
        ax[1].axvspan(0.5, 30, color='0.9', zorder=-1)
        ax2.legend(fontsize=7, loc='upper right')
        save_png(fig, out / f'sperling_{_slug(topic)}_{axis}.png', files, dpi=90)
    return files
