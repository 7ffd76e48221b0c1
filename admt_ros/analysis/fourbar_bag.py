"""Four-bar analysis of a recorded bag: the impact list, the drive period and the figures
(phase portraits, Poincaré map, contact force and penetration, spectrum) that
``admt-ros analyze BAG --plots DIR`` writes for a /fourbar/ bag, and the 'fourbar' section
of ``admt-ros analyze`` (registered on import; the metrics are :mod:`.nonlinear`'s).
Pure numpy + the plots helper.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from .nonlinear import analyze_fourbar_bag, poincare_section, power_spectrum

MARKDOWN_IMPACTS = 30          # rows of the impact list shown in Markdown (the JSON has all)


def drive_period(t, crank) -> float | None:
    """Period of the crank oscillation from the mean crossings of its angle (None if fewer
    than two crossings in the same direction)."""
    t = np.asarray(t, float)
    c = np.asarray(crank, float) - np.mean(crank)
    up = np.flatnonzero((c[:-1] < 0) & (c[1:] >= 0))
    if len(up) < 2:
        return None
    tc = t[up] - c[up] * (t[up + 1] - t[up]) / (c[up + 1] - c[up])
    return float(np.mean(np.diff(tc)))


def impact_list(t, contact_values, labels, delta=None) -> list[dict]:
    """One row per contact onset (each step of the plant's cumulative impact counter):
    time, impact velocity, peak force and largest penetration until the joint is free again."""
    lab = list(labels)
    v = np.asarray(contact_values, float)
    t = np.asarray(t, float)
    if not len(t) or 'impacts' not in lab:
        return []
    imp = v[:, lab.index('impacts')]
    mode = v[:, lab.index('mode')] if 'mode' in lab else None
    pk = v[:, lab.index('peak_force')] if 'peak_force' in lab else v[:, lab.index('force')]
    vel = v[:, lab.index('impact_velocity')] if 'impact_velocity' in lab else np.full(len(t), np.nan)
    onsets = np.flatnonzero(np.diff(imp) > 0) + 1
    rows = []
    for n, k in enumerate(onsets):
        end = onsets[n + 1] if n + 1 < len(onsets) else len(t)
        if mode is not None:
            free = np.flatnonzero(mode[k:end] == 0)
            end = k + (free[0] + 1 if len(free) else end - k)
        seg = slice(k, max(end, k + 1))
        rows.append({'index': int(imp[k]), 't_s': float(t[k]), 'impact_velocity_m_s': float(vel[k]),
                     'peak_force_n': float(np.max(pk[seg])),
                     'max_penetration_m': float(np.max(delta[seg])) if delta is not None else None,
                     'new_in_step': int(imp[k] - imp[k - 1])})
    return rows


def _get(store, suffix):
    for name, s in store.series.items():
        if name.startswith('/fourbar/') and name.endswith(suffix) and len(s):
            return s
    return None


def plots(store, rep, outdir, notes: list | None = None) -> list[str]:
    from .plots import plain_log_ticks, pyplot, save_png
    plt = pyplot()
    out = Path(outdir)
    files: list = []
    js, ct, cl = _get(store, '/joint_states'), _get(store, '/contact'), _get(store, '/clearance')
    if js is not None:
        q, qd = js.array('position'), js.array('velocity')
        names = list(js.labels) or ['crank', 'coupler', 'rocker']
        fig, axes = plt.subplots(1, 2, figsize=(10, 4.2))
        for ax, j in zip(axes, (1, 2)):
            ax.plot(q[:, j], qd[:, j], lw=0.6)
            ax.plot(q[0, j], qd[0, j], 'go', ms=5, label='start')
            ax.set_xlabel(f'{names[j]} angle θ{j + 2} [rad]')
            ax.set_ylabel(f'{names[j]} rate ω{j + 2} [rad/s]')
            ax.set_title(f'{names[j].capitalize()} phase portrait')
            ax.legend(loc='best')
        fig.suptitle(f'Four-bar phase portraits from the bag ({js.t[-1] - js.t[0]:.3g} s)')
        save_png(fig, out / 'fourbar_phase.png', files)
        T = (rep.get('fourbar') or {}).get('drive_period_s')
        pc = poincare_section(js.t, [q[:, 1], qd[:, 1]], T, t_start=js.t[0]) if T else np.zeros((0, 2))
        if len(pc) >= 2:
            fig, ax = plt.subplots(figsize=(6, 5))
            ax.plot(pc[:, 0], pc[:, 1], 'o', ms=4)
            ax.set_xlabel('coupler angle θ3 [rad]')
            ax.set_ylabel('coupler rate ω3 [rad/s]')
            ax.set_title(f'Coupler Poincaré map at the drive period T = {T:.4g} s ({len(pc)} points)')
            save_png(fig, out / 'fourbar_poincare.png', files)
        elif notes is not None:
            notes.append(f'fourbar_poincare.png not written: {len(pc)} Poincaré point(s) in the '
                         f'{js.t[-1] - js.t[0]:.3g} s record '
                         + (f'(drive period {T:.3g} s)' if T else '(drive period not found: under two crank cycles)')
                         + '; the map needs at least 2 (record at least 2 drive periods)')
        f, P = power_spectrum(js.t, qd[:, 1])
        fig, ax = plt.subplots(figsize=(9, 4))
        # log frequency: the drive harmonics (a few Hz) and the contact content (hundreds of Hz) both
        # read; on a linear axis to Nyquist the low harmonics filled its left eighth
        ax.loglog(f[1:], P[1:] + 1e-300, lw=0.8)
        ax.set_xlim(f[1], f[-1])
        top = float(np.max(P[1:])) if len(P) > 1 else 1.0
        ax.set_ylim(max(float(np.min(P[1:][P[1:] > 0])) if np.any(P[1:] > 0) else top * 1e-10, top * 1e-10),
                    top * 3.0)
        if T:
            for k in range(1, 6):
                if k / T <= f[-1]:
                    ax.axvline(k / T, color='0.5', ls=':', lw=0.8, label='drive frequency 1/T and harmonics' if k == 1 else None)
            ax.legend(loc='lower left', fontsize=8)
        plain_log_ticks(ax, 'x')
        ax.set_xlabel('f [Hz] (log scale, first bin to Nyquist)')
        ax.set_ylabel('PSD of ω3 [(rad/s)²/Hz]')
        ax.set_title('Power spectrum of the coupler angular velocity (Hann window)'
                     + (f'; drive period T = {T:.4g} s' if T else ''))
        save_png(fig, out / 'fourbar_spectrum.png', files)
    if ct is not None:
        lab = list(ct.labels)
        v = ct.array('position')
        force = v[:, lab.index('force')] if 'force' in lab else None
        fig, axes = plt.subplots(2, 1, figsize=(10, 5.5), sharex=True)
        if force is not None:
            axes[0].plot(ct.t, force, lw=0.7, label='contact force')
        if 'peak_force' in lab:
            axes[0].plot(ct.t, v[:, lab.index('peak_force')], lw=0.5, alpha=0.7, label='peak in the control period')
        ons = [r['t_s'] for r in (rep.get('fourbar') or {}).get('impact_list', [])]
        for x in ons:
            axes[0].axvline(x, color='r', lw=0.4, alpha=0.4)
        axes[0].set_ylabel('contact force [N]')
        axes[0].set_title(f'Clearance joint contact: force ({len(ons)} impact onsets, red lines)')
        axes[0].legend(loc='upper right')
        if cl is not None and 'delta' in cl.labels:
            d = cl.array('position')[:, list(cl.labels).index('delta')]
            axes[1].plot(cl.t, np.maximum(d, 0.0) * 1e6, lw=0.7, color='C2')
            axes[1].set_ylabel('penetration δ [µm]')
            axes[1].set_title('Penetration of the journal into the bearing, δ = max(|e| − c, 0) (0 = no contact)')
        axes[1].set_xlabel('t [s]')
        save_png(fig, out / 'fourbar_contact.png', files)
    return files


def markdown(sec: dict) -> list[str]:
    from .fmt import table
    scal = [(k, v) for k, v in sec.items() if not isinstance(v, (dict, list))]
    scal += [(f'mode share: {k}', v) for k, v in (sec.get('mode_share') or {}).items()]
    out = table(['quantity', 'value'], scal)
    rows = sec.get('impact_list') or []
    if rows:
        n = min(len(rows), MARKDOWN_IMPACTS)
        out += ['', f'**Impacts** ({len(rows)} onsets' + (f', the first {n} shown; the JSON report lists all' if n < len(rows) else '')
                + ')', '']
        out += table(['#', 't [s]', 'impact velocity [m/s]', 'peak force [N]', 'max penetration [m]'],
                     [(r['index'], r['t_s'], r['impact_velocity_m_s'], r['peak_force_n'], r['max_penetration_m'])
                      for r in rows[:n]])
    return out


# ----------------------------------------------------------------------------- admt-ros analyze
def _bag_section(store, topics, options=None):
    """Analyzer for ``admt-ros analyze``: the four-bar section from the plant's topics."""
    def find(suffix):
        for name in topics:
            if name.endswith(suffix):
                return store.series.get(name)
        return None
    js, ct, cl = find('/joint_states'), find('/contact'), find('/clearance')
    if js is None and ct is None:
        return None
    kw = {}
    if js is not None and len(js):
        kw['joint_states'] = {'t': js.t, 'position': js.array('position'), 'velocity': js.array('velocity'),
                              'effort': js.array('effort')}
    if ct is not None and len(ct):
        kw['contact'] = {'t': ct.t, 'values': ct.array('position'), 'labels': ct.labels}
    if cl is not None and len(cl):
        kw['clearance'] = {'t': cl.t, 'values': cl.array('position'), 'labels': cl.labels}
    if not kw:
        return None
    if js is not None and len(js) >= 4:
        kw['drive_period'] = drive_period(js.t, js.array('position')[:, 0])
    sec = analyze_fourbar_bag(**kw)
    sec['drive_period_s'] = kw.get('drive_period')
    if not kw.get('drive_period'):
        sec['poincare'] = 'not computed: the record holds fewer than two crank periods'
    if ct is not None and len(ct):
        delta = None
        if cl is not None and 'delta' in cl.labels and len(cl) == len(ct):
            delta = cl.array('position')[:, list(cl.labels).index('delta')]
        sec['impact_list'] = impact_list(ct.t, ct.array('position'), ct.labels, delta)
    return sec


try:  # register with the analysis CLI (pure: report.py imports no rclpy)
    from .plots import PLOTTERS as _PLOTTERS
    from .report import SECTION_MARKDOWN as _MD
    from .report import register as _register
    _register('fourbar', r'^/fourbar/')(_bag_section)
    _PLOTTERS['fourbar'] = plots
    _MD['fourbar'] = markdown
except ImportError:  # pragma: no cover
    pass
