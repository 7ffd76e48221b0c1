"""`admt-ros reproduce train`: Sperling ride quality / comfort vs speed and FRA class.

Passenger coach 10-100 m/s and freight wagon 5-30 m/s on FRA classes 1, 4, 5, 6
(train paper, Figs. 3-7), batch fast path of :class:`admt_ros.models.train.TrainPlant`,
Sperling from :mod:`admt_ros.analysis.sperling` (spectral method, Eq. 1, 0.5-30 Hz) at
the car-body floor over the front bogie, at the centre and over the rear bogie. The
headline value of a cell is the worst of the three positions; all three are in the JSON.
The grid runs on the sweep engine (sweep: local processes, or a Dask cluster with
``--scheduler``) with a progress bar; ``sperling_cell`` is the same cell for `admt-ros sweep`.
"""
from __future__ import annotations

import json
import os
import time
from pathlib import Path

import numpy as np
from ..core.cliargs import int_range, positive

# The paper's reported values (text of section 4; they are vertical ride comfort: the
# verbal labels quoted with them are Table 2's): {train: {class: {speed: value}}}
PAPER = {
    'passenger': {6: {10.0: 0.61, 100.0: 1.86}, 5: {10.0: 0.66, 100.0: 1.99}, 4: {10.0: 0.78, 100.0: 2.25}},
    'freight': {6: {5.0: 1.18, 30.0: 2.32}, 5: {5.0: 1.48, 30.0: 2.80}},
}
SPEEDS = {'passenger': [10.0, 20.0, 30.0, 40.0, 50.0, 60.0, 70.0, 80.0, 90.0, 100.0],
          'freight': [5.0, 10.0, 15.0, 20.0, 25.0, 30.0]}
QUICK_SPEEDS = {'passenger': [10.0, 50.0, 100.0], 'freight': [5.0, 15.0, 30.0]}
CLASSES = [1, 4, 5, 6]
POSITIONS = ('front', 'centre', 'rear')
AV = {1: 1.2107, 2: 1.0181, 3: 0.6816, 4: 0.5376, 5: 0.2095, 6: 0.0339}


def add_arguments(p):
    p.add_argument('--json', metavar='PATH', help='write the results as JSON')
    p.add_argument('--plots', metavar='DIR', help='write PNG figures (Figs. 3-7 analogues)')
    p.add_argument('--markdown', metavar='PATH', help='write the tables as Markdown')
    p.add_argument('--trains', nargs='+', default=['passenger', 'freight'], choices=['passenger', 'freight'],
                   help='vehicles to run (default both)')
    p.add_argument('--classes', nargs='+', type=int, default=CLASSES, help='FRA classes (default 1 4 5 6)')
    p.add_argument('--passenger-speeds', nargs='+', type=positive('m/s'), help='m/s (default 10 20 ... 100)')
    p.add_argument('--freight-speeds', nargs='+', type=positive('m/s'), help='m/s (default 5 10 ... 30)')
    p.add_argument('--duration', type=positive('s'), default=40.0, help='evaluated record per cell after the lead-in [s]')
    p.add_argument('--dt', type=positive('s'), default=0.002, help='sample period [s] (500 Hz)')
    p.add_argument('--seed', type=int_range(0), default=0, help='track irregularity seed (same track for every cell)')
    p.add_argument('--band', type=float, nargs=2, default=[1.524, 304.8], metavar=('MIN', 'MAX'),
                   help='irregularity wavelength band [m] (default the FRA 1.524-304.8 m)')
    p.add_argument('--method', default='spectral', choices=['spectral', 'psd'], help='Sperling form (Eq. 1 or Eq. 2)')
    p.add_argument('--window', type=float, default=0.0, metavar='S',
                   help='Sperling per S-second window, averaged (default 0: the whole record)')
    p.add_argument('--quick', action='store_true', help='coarse grid (3 speeds per train) and 15 s records')
    p.add_argument('--wheelset-model', default='track_following', choices=['track_following', 'creep'],
                   help='wheelsets tied to the rails (default) or on wheel-rail creep (docs/train.md section 9)')
    p.add_argument('--workers', type=int_range(0), default=0, help='local processes (default: all cores)')
    p.add_argument('--scheduler', metavar='ADDRESS', help='run the grid on a Dask cluster (tcp://host:port)')
    p.add_argument('--no-progress', action='store_true',
                   help='no progress (a bar on a terminal, otherwise a status line every few cells)')


def cell_settings(train, track_class, speed, duration, dt=0.002, seed=0, band=(1.524, 304.8)):
    """TrainPlant parameters and the time skipped (lead-in, start-up) for one cell."""
    lead_in = 50.0
    skip = lead_in / speed + 2.0
    length = max(20000.0, speed * (duration + skip) + 200.0, 2 * band[1])
    params = dict(vehicle=train, speed=float(speed), track_class=int(track_class), track_seed=int(seed),
                  track_length=float(length), lead_in=lead_in, wavelength_band=[float(band[0]), float(band[1])])
    return params, skip


def run_cell(train, track_class, speed, duration=40.0, dt=0.002, seed=0, method='spectral',
             band=(1.524, 304.8), window_s=0.0, wheelset_model='track_following', **plant_params):
    """Simulate one cell (batch fast path) and compute its Sperling indices.

    ``plant_params``: further TrainPlant parameters (e.g. suspension values), so a study can
    sweep any of them."""
    from ..analysis.sperling import sperling
    from ..models.train import TrainPlant
    params, skip = cell_settings(train, track_class, speed, duration, dt, seed, band)
    params['wheelset_model'] = wheelset_model
    params.update(plant_params)
    t0 = time.perf_counter()
    plant = TrainPlant(**params)
    res = plant.simulate_fast(skip + duration, dt=dt)
    k0 = int(round(skip / dt))
    acc = res['acc'][k0:]
    fs = 1.0 / dt
    out = {'train': train, 'track_class': int(track_class), 'speed_m_s': float(speed)}
    per = {}
    for axis, ax in (('vertical', 2), ('lateral', 1)):
        vals = []
        for i, pos in enumerate(POSITIONS):
            r = sperling(acc[:, i, ax], fs, axis=axis, method=method, window_s=window_s or None)
            if window_s:            # mean of the windowed values instead of the whole record
                vals.append((float(np.mean(r.window_quality)), float(np.mean(r.window_comfort))))
            else:
                vals.append((r.ride_quality, r.ride_comfort))
            per.setdefault(pos, {})[axis] = {'ride_quality': vals[-1][0], 'ride_comfort': vals[-1][1],
                                             'rms_m_s2': float(np.std(acc[:, i, ax]))}
        q = max(v[0] for v in vals)
        c = max(v[1] for v in vals)
        out[f'{axis}_ride_quality'] = float(q)
        out[f'{axis}_ride_comfort'] = float(c)
    from ..analysis.sperling import comfort_label, quality_label
    out['vertical_comfort_label'] = comfort_label(out['vertical_ride_comfort'])
    out['vertical_quality_label'] = quality_label(out['vertical_ride_quality'])
    out['positions'] = per
    out['samples'] = int(acc.shape[0])
    out['wall_s'] = time.perf_counter() - t0
    return out


def sperling_cell(vehicle='passenger', track_class=5, speed=50.0, duration=40.0, dt=0.002, track_seed=0,
                  method='spectral', wavelength_band=(1.524, 304.8), window_s=0.0, **plant_params):
    """One cell of a train study (``admt-ros sweep``; config/studies/train_sperling.yaml): the
    cell of ``reproduce train`` with TrainPlant's own parameter names; any other TrainPlant
    parameter may be swept too (``plant_params``)."""
    return run_cell(vehicle, track_class, speed, duration, dt, track_seed, method, tuple(wavelength_band),
                    window_s, **plant_params)


def _study_specs():
    from ..core.params import Param
    from ..models.train import TrainPlant
    return TrainPlant.PARAMS + (
        Param('duration', 40.0, 'evaluated record after the lead-in', 's', min=0.0, exclusive_min=True),
        Param('dt', 0.002, 'sample period', 's', min=0.0, exclusive_min=True),
        Param('method', 'spectral', 'Sperling form', '', 'str', choices=('spectral', 'psd')),
        Param('window_s', 0.0, 'Sperling per window, averaged (0: whole record)', 's', min=0.0))


sperling_cell.PARAMS = _study_specs          # a callable: the model module is imported when a study asks
sperling_cell.METRICS = {
    **{f'{a}_ride_{k}': 'Wz' for a in ('vertical', 'lateral') for k in ('quality', 'comfort')},
    'vertical_comfort_label': '', 'vertical_quality_label': '', 'samples': '', 'wall_s': 's',
    'train': '', 'track_class': '', 'speed_m_s': 'm/s',
    **{f'positions.{p}.{a}.{k}': u for p in POSITIONS for a in ('vertical', 'lateral')
       for k, u in (('ride_quality', 'Wz'), ('ride_comfort', 'Wz'), ('rms_m_s2', 'm/s^2'))},
}


def warm_up():
    """Worker warm-up: load the train's compiled kernels (numba cache) before the first cell."""
    from ..models.train import TrainPlant
    for v in ('passenger', 'freight'):
        TrainPlant(vehicle=v, speed=20.0, track_class=6, track_length=400.0).simulate_fast(0.01)


WARM_UP = 'admt_ros.reproduce.train:warm_up'
sperling_cell.WARM_UP = WARM_UP


def _grid_cell(item):
    """Engine task of ``run_grid`` (a top-level function: picklable by reference)."""
    (tr, c, v), kw = item
    return run_cell(tr, c, v, **kw)


def _grid(args):
    speeds = {'passenger': args.passenger_speeds or (QUICK_SPEEDS if args.quick else SPEEDS)['passenger'],
              'freight': args.freight_speeds or (QUICK_SPEEDS if args.quick else SPEEDS)['freight']}
    from ..core.params import ParameterError
    for c in args.classes:
        if c not in AV:
            raise ParameterError('classes', f'FRA classes are 1-6 (got {c})')
    for tr in args.trains:
        for v in speeds[tr]:
            if not v > 0:
                raise ParameterError(f'{tr}_speeds', f'must be > 0 m/s (got {v})')
    return [(tr, c, v) for tr in args.trains for c in args.classes for v in speeds[tr]]


def run_grid(cells, duration, dt=0.002, seed=0, method='spectral', workers=0, progress=True,
             band=(1.524, 304.8), window_s=0.0, wheelset_model='track_following', scheduler=None,
             **plant_params):
    """Run the cells (train, class, speed) on the sweep engine (sweep: ``workers`` local
    processes, or the Dask cluster at ``scheduler``); results in cell order. Local worker
    processes start with forkserver: a script calling this must guard its entry point with
    ``if __name__ == '__main__'``."""
    from ..sweep.engine import map_cells
    kw = dict(duration=duration, dt=dt, seed=seed, method=method, band=band, window_s=window_s,
              wheelset_model=wheelset_model, **plant_params)
    # cells of one (train, class) in a row: a worker reuses their track and discretisation
    return map_cells(_grid_cell, [(cell, kw) for cell in cells], workers=workers or None, scheduler=scheduler,
                     progress=progress, desc='train Sperling grid', warm_up=WARM_UP)


def comparison(cells):
    """Our vertical ride comfort (and quality) beside every value the paper reports."""
    rows = []
    idx = {(r['train'], r['track_class'], r['speed_m_s']): r for r in cells}
    for tr, by_class in PAPER.items():
        for c, by_speed in by_class.items():
            for v, paper in by_speed.items():
                r = idx.get((tr, c, v))
                if r is None:
                    continue
                ours = r['vertical_ride_comfort']
                rows.append({'train': tr, 'track_class': c, 'speed_m_s': v, 'paper': paper,
                             'ours_vertical_ride_comfort': ours,
                             'ours_vertical_ride_quality': r['vertical_ride_quality'],
                             'ours_centre_vertical_ride_comfort': r['positions']['centre']['vertical']['ride_comfort'],
                             'ratio': ours / paper, 'within_1_5x': bool(1 / 1.5 <= ours / paper <= 1.5)})
    return rows


def trends(cells):
    """Does the index rise with speed and with irregularity amplitude? Class ratios vs theory."""
    out = {}
    for tr in sorted({r['train'] for r in cells}):
        rs = [r for r in cells if r['train'] == tr]
        classes = sorted({r['track_class'] for r in rs})
        speeds = sorted({r['speed_m_s'] for r in rs})
        tab = {(r['track_class'], r['speed_m_s']): r for r in rs}
        d = {}
        for key in ('vertical_ride_comfort', 'vertical_ride_quality', 'lateral_ride_comfort', 'lateral_ride_quality'):
            rise_speed = [tab[(c, b)][key] >= tab[(c, a)][key] for c in classes for a, b in zip(speeds[:-1], speeds[1:])
                          if (c, a) in tab and (c, b) in tab]
            # worse class (smaller number) >= better class at the same speed
            rise_class = [tab[(a, v)][key] >= tab[(b, v)][key] for v in speeds for a, b in zip(classes[:-1], classes[1:])
                          if (a, v) in tab and (b, v) in tab]
            d[key] = {'rises_with_speed_fraction': float(np.mean(rise_speed)) if rise_speed else None,
                      'rises_with_amplitude_fraction': float(np.mean(rise_class)) if rise_class else None}
        # measured class ratio vs a linear model driven by the vertical PSD: (Av_c / Av_6)^0.15
        ratios = {}
        if 6 in classes:
            for c in classes:
                if c == 6:
                    continue
                meas = [tab[(c, v)]['vertical_ride_comfort'] / tab[(6, v)]['vertical_ride_comfort']
                        for v in speeds if (c, v) in tab and (6, v) in tab]
                ratios[str(c)] = {'measured_mean': float(np.mean(meas)), 'linear_theory': (AV[c] / AV[6]) ** 0.15}
        d['class_ratio_to_class6_vertical_comfort'] = ratios
        out[tr] = d
    return out


def markdown(cells, comp) -> str:
    lines = []
    for tr in ('passenger', 'freight'):
        rs = [r for r in cells if r['train'] == tr]
        if not rs:
            continue
        classes = sorted({r['track_class'] for r in rs}, reverse=True)
        speeds = sorted({r['speed_m_s'] for r in rs})
        tab = {(r['track_class'], r['speed_m_s']): r for r in rs}
        for key, title in (('vertical_ride_comfort', 'vertical ride comfort'),
                           ('vertical_ride_quality', 'vertical ride quality'),
                           ('lateral_ride_comfort', 'lateral ride comfort'),
                           ('lateral_ride_quality', 'lateral ride quality')):
            has_paper = key == 'vertical_ride_comfort' and any(
                PAPER.get(tr, {}).get(c, {}).get(v) is not None for c in classes for v in speeds)
            note = ('paper in brackets' if has_paper else
                    'the paper reports values for vertical ride comfort only' if key != 'vertical_ride_comfort'
                    else 'the paper reports none of these cells')
            lines.append(f'\n**{tr}: {title} Wz** (worst floor position; {note})\n')
            lines.append('| v [m/s] | ' + ' | '.join(f'class {c}' for c in classes) + ' |')
            lines.append('|---|' + '---|' * len(classes))
            for v in speeds:
                cells_txt = []
                for c in classes:
                    r = tab.get((c, v))
                    txt = f'{r[key]:.2f}' if r else '-'
                    p = PAPER.get(tr, {}).get(c, {}).get(v)
                    if p is not None and key == 'vertical_ride_comfort':
                        txt += f' ({p:.2f})'
                    cells_txt.append(txt)
                lines.append(f'| {v:g} | ' + ' | '.join(cells_txt) + ' |')
    if comp:
        lines.append('\n**Paper vs ours (vertical ride comfort)**\n')
        lines.append('| train | class | v [m/s] | paper | ours (worst position) | ours (centre) | ours / paper |')
        lines.append('|---|---|---|---|---|---|---|')
        for c in comp:
            lines.append(f"| {c['train']} | {c['track_class']} | {c['speed_m_s']:g} | {c['paper']:.2f} | "
                         f"{c['ours_vertical_ride_comfort']:.2f} | {c['ours_centre_vertical_ride_comfort']:.2f} | {c['ratio']:.2f} |")
    return '\n'.join(lines) + '\n'


def plots(cells, outdir, args):
    from ..analysis.plots import pyplot, save_png
    plt = pyplot()

    from ..models import track as trk
    from ..models.train import TrainPlant
    out = Path(outdir)
    out.mkdir(parents=True, exist_ok=True)
    files = []
    # Fig. 3: irregularities of the classes
    fig, axs = plt.subplots(3, 1, figsize=(9, 7), sharex=True)
    for c in sorted(set(args.classes)):
        p = trk.generate(c, length=20000.0, ds=0.19, seed=args.seed)
        s = np.arange(0, 1000.0, 0.19)
        v = p.sample(s)
        for i, ch in enumerate(trk.CHANNELS):
            axs[i].plot(s, v[i] * 1e3, lw=0.7, label=f'class {c}')
            axs[i].set_ylabel(f'{ch} irregularity [mm]')
    axs[0].legend(ncol=4, fontsize=8)
    axs[-1].set_xlabel('track position s [m]')
    fig.suptitle('Fig. 3: generated FRA track irregularities per class, first 1 km (seed %d)' % args.seed)
    save_png(fig, out / 'train_fig3_irregularity.png', files)
    # Fig. 4: car body and bogie vertical accelerations, passenger class 5 at 50 m/s
    plant = TrainPlant(vehicle='passenger', speed=50.0, track_class=5, track_seed=args.seed)
    r = plant.simulate_fast(12.0)
    ss = plant.ss
    n = plant.n
    qdd = r['x'][:, :2 * n] @ np.hstack([-ss.Minv @ ss.K, -ss.Minv @ ss.C]).T
    ib = plant.joint_names.index('bogie1_z')
    fig, ax = plt.subplots(figsize=(9, 4))
    ax.plot(r['t'], qdd[:, ib], lw=0.6, label='bogie frame 1, vertical')
    ax.plot(r['t'], r['acc'][:, 0, 2], lw=0.8, label='car body floor over bogie 1, vertical')
    ax.set_xlabel('t [s]')
    ax.set_ylabel('acceleration [m/s$^2$]')
    ax.legend()
    ax.set_title('Fig. 4: vertical accelerations, passenger coach, FRA class 5, 50 m/s')
    save_png(fig, out / 'train_fig4_accelerations.png', files)
    # Figs. 5, 6: index vs speed per class, paper points
    for tr, figname in (('passenger', 'train_fig5_passenger.png'), ('freight', 'train_fig6_freight.png')):
        rs = [c for c in cells if c['train'] == tr]
        if not rs:
            continue
        fig, axs = plt.subplots(2, 2, figsize=(10, 7), sharex=True)
        for ax, key in zip(axs.flat, ('vertical_ride_comfort', 'vertical_ride_quality',
                                      'lateral_ride_comfort', 'lateral_ride_quality')):
            for c in sorted({x['track_class'] for x in rs}):
                pts = sorted((x['speed_m_s'], x[key]) for x in rs if x['track_class'] == c)
                line, = ax.plot(*zip(*pts), 'o-', ms=3, label=f'class {c} (ours)')
                if key == 'vertical_ride_comfort' and c in PAPER[tr]:
                    pv = sorted(PAPER[tr][c].items())
                    ax.plot(*zip(*pv), 's', ms=8, color=line.get_color(), mfc='none', label=f'class {c} (paper, reported points)')
            ax.set_title(key.replace('_', ' '))
            ax.grid(alpha=0.3)
            ax.set_ylabel('Sperling index Wz [-]')
        for ax in axs[-1]:
            ax.set_xlabel('speed [m/s]')
        # one legend column per class: ours above, the paper's points (where it reports them) below
        from matplotlib.lines import Line2D
        got = dict(zip(*reversed(axs[0, 0].get_legend_handles_labels())))
        classes = sorted({x['track_class'] for x in rs})
        h, lab = [], []
        for c in classes:
            for name in (f'class {c} (ours)', f'class {c} (paper, reported points)'):
                h.append(got.get(name, Line2D([], [], ls='none')))
                lab.append(name if name in got else ' ')
        fig.legend(h, lab, loc='upper center', ncol=len(classes), fontsize=8, bbox_to_anchor=(0.5, 0.955))
        fig.suptitle(f'Fig. {5 if tr == "passenger" else 6}: {tr} Sperling index against speed per FRA class '
                     '(worst floor position; squares: the paper)\n\n\n')
        save_png(fig, out / figname, files)
    # Fig. 7: paper vs ours
    comp = comparison(cells)
    if comp:
        fig, ax = plt.subplots(figsize=(11, 4.8))
        lab = [f"{c['train']}\nclass {c['track_class']}\n{c['speed_m_s']:g} m/s" for c in comp]
        xs = np.arange(len(comp))
        ax.bar(xs - 0.2, [c['paper'] for c in comp], 0.4, label='paper (reported)')
        ax.bar(xs + 0.2, [c['ours_vertical_ride_comfort'] for c in comp], 0.4, label='ours (worst floor position)')
        ax.set_xticks(xs, lab, fontsize=8)
        ax.set_ylabel('vertical ride comfort Wz [-]')
        ax.legend()
        ax.set_title('Fig. 7: vertical ride comfort, the paper\'s reported values beside ours')
        save_png(fig, out / 'train_fig7_comparison.png', files)
    return [str(f) for f in files]


def run(args) -> int:
    duration = args.duration
    if args.quick and duration == 40.0:
        duration = 15.0
    from ..core.params import ParameterError
    if not duration > 0:
        raise ParameterError('duration', f'must be > 0 s (got {duration})')
    cells = _grid(args)
    t0 = time.perf_counter()
    band = tuple(args.band)
    from ..models.track import check_band
    check_band(band)
    if args.window < 0 or (args.window and args.window > duration):
        raise ParameterError('window', f'must be 0 (whole record) or a window length <= the {duration:g} s record (got {args.window:g})')
    results = run_grid(cells, duration, args.dt, args.seed, args.method, args.workers, not args.no_progress, band,
                       args.window, args.wheelset_model, scheduler=args.scheduler)
    wall = time.perf_counter() - t0
    comp = comparison(results)
    tr = trends(results)
    md = markdown(results, comp)
    print(md)
    where = args.scheduler or f'{args.workers or os.cpu_count()} local workers'
    print(f'grid: {len(results)} cells, {wall:.1f} s wall on {where}')
    def pct(x):
        return 'n/a' if x is None else f'{x:.0%}'
    for name, d in tr.items():
        vc = d['vertical_ride_comfort']
        print(f"{name}: vertical comfort rises with speed in {pct(vc['rises_with_speed_fraction'])} of steps, "
              f"with amplitude in {pct(vc['rises_with_amplitude_fraction'])} of pairs; class ratios "
              + ', '.join(f"{c}: {v['measured_mean']:.2f} (linear {v['linear_theory']:.2f})"
                          for c, v in d['class_ratio_to_class6_vertical_comfort'].items()))
    files = plots(results, args.plots, args) if args.plots else []
    if args.markdown:
        Path(args.markdown).parent.mkdir(parents=True, exist_ok=True)
        Path(args.markdown).write_text(md)
    if args.json:
        doc = {'description': 'Sperling indices of the passenger coach and freight wagon vs speed and FRA class',
               'settings': {'duration_s': duration, 'dt_s': args.dt, 'seed': args.seed, 'method': args.method,
                            'window_s': args.window or None, 'wheelset_model': args.wheelset_model,
                            'wavelength_band_m': list(band),
                            'band_hz': [0.5, 30.0], 'positions': list(POSITIONS),
                            'headline': 'worst of the three floor positions'},
               'cells': results, 'paper': {tr_: {str(c): {str(v): x for v, x in d.items()} for c, d in by.items()}
                                           for tr_, by in PAPER.items()},
               'comparison': comp, 'trends': tr, 'wall_time_s': wall, 'plots': files}
        Path(args.json).parent.mkdir(parents=True, exist_ok=True)
        Path(args.json).write_text(json.dumps(doc, indent=1))
    return 0
