"""Pictures of a plant's MarkerArray drawing without RViz: the MarkerSpecs a plant publishes
on <ns>/markers, projected onto the plane the mechanism moves in (matplotlib, PNG).

    admt-ros draw continuum_circle_smbsc --times 0 0.5 2 --png out/continuum.png
"""
from __future__ import annotations

import textwrap
from pathlib import Path

import numpy as np
from ..core.cliargs import non_negative, positive

PLANES = {'xz': (0, 2), 'xy': (0, 1), 'yz': (1, 2)}


def best_plane(specs) -> str:
    """The coordinate plane with the largest spread of the drawn points."""
    pts = np.concatenate([np.asarray(s.points, float).reshape(-1, 3) for s in specs]) if specs else np.zeros((1, 3))
    spread = np.ptp(pts, axis=0)
    return max(PLANES, key=lambda k: spread[PLANES[k][0]] * spread[PLANES[k][1]] + 1e-12 * sum(spread[list(PLANES[k])]))


def draw(ax, specs, plane: str, alpha: float = 1.0):
    i, j = PLANES[plane]
    for s in specs:
        pts = np.asarray(s.points, float).reshape(-1, 3)
        col = tuple(s.color[:3]) + (alpha * s.color[3],)
        w = max(1.0, 200.0 * float(s.scale[0]))
        if s.kind == 'line_strip':
            ax.plot(pts[:, i], pts[:, j], '-', color=col, lw=w)
        elif s.kind == 'line_list':
            for a, b in zip(pts[0::2], pts[1::2]):
                ax.plot([a[i], b[i]], [a[j], b[j]], '-', color=col, lw=w)
        elif s.kind == 'arrow' and len(pts) >= 2:
            ax.annotate('', xy=(pts[1, i], pts[1, j]), xytext=(pts[0, i], pts[0, j]),
                        arrowprops={'arrowstyle': '->', 'color': col})
            ax.update_datalim(pts[:2][:, [i, j]])
        elif s.kind in ('sphere_list', 'points'):
            ax.plot(pts[:, i], pts[:, j], 'o', color=col, ms=4)
        elif s.kind in ('cube', 'cylinder', 'sphere'):
            _solid(ax, s, i, j, col)


def _rotation(q):
    x, y, z, w = q
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                     [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                     [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])


def _solid(ax, s, i, j, col):
    """A cube, cylinder or sphere marker projected with its orientation: a sphere, or a
    cylinder seen along its axis, is a circle; otherwise the outline of the oriented box."""
    from matplotlib.patches import Circle, Polygon
    c = np.asarray(s.points, float).reshape(-1, 3)[0]
    sc = np.asarray(s.scale, float)
    R = _rotation(s.orientation)
    normal = np.zeros(3)
    normal[3 - i - j] = 1.0
    if s.kind == 'sphere' or (s.kind == 'cylinder' and abs(R[:, 2] @ normal) > 0.95):
        ax.add_patch(Circle((c[i], c[j]), sc[0] / 2, facecolor=col, edgecolor='k', lw=0.4))
        ax.update_datalim([(c[i] - sc[0] / 2, c[j] - sc[0] / 2), (c[i] + sc[0] / 2, c[j] + sc[0] / 2)])
        return
    corners = np.array([[sx, sy, sz] for sx in (-.5, .5) for sy in (-.5, .5) for sz in (-.5, .5)]) * sc
    pts = (corners @ R.T + c)[:, [i, j]]
    try:
        from scipy.spatial import ConvexHull
        pts = pts[ConvexHull(pts).vertices]
    except Exception:              # noqa: BLE001 - a flat box: its extreme points
        pts = pts[[0, 1, 3, 2]]
    ax.add_patch(Polygon(pts, closed=True, facecolor=col, edgecolor='k', lw=0.4))
    ax.update_datalim(pts)


# plants drawn in two views by default, and what the views are called
VIEWS = {'train': (('xz', 'side-on'), ('yz', 'end-on')), 'prr3': (('xz', 'along the rails'), ('yz', 'across the rails'))}


def _extent(specs_list, plane):
    """(xlim, ylim) the frames fill in a plane (drawn once on a scratch axis)."""
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots()
    for specs in specs_list:
        draw(ax, specs, plane)
    ax.margins(0.06)
    ax.autoscale_view()
    lims = ax.get_xlim(), ax.get_ylim()
    plt.close(fig)
    return lims


def draw_scenario(name: str, times, png: str, plane: str | None = None, exaggeration: float | None = None) -> str:
    from ..core import scenario as scn
    from ..core.sim import simulate
    from .plots import pyplot, save_png
    s = scn.load(name)
    if exaggeration is not None:
        s.plant.params = {**s.plant.params, 'marker_exaggeration': float(exaggeration)}
    plant, ctrl, ref = scn.build(s)
    times = sorted(float(t) for t in times)
    res = simulate(plant, ctrl, ref, duration=max(times[-1], plant.default_dt), dt=s.dt, record_outputs=False)
    # re-run to each time to get the full state (the result holds measured joints only)
    x = np.array(plant.initial_state(), float)
    dt = res.t[1] - res.t[0] if len(res.t) > 1 else (s.dt or plant.default_dt)
    k_done = 0
    u_of = {round(t, 9): u for t, u in zip(res.t, res.u)}
    frames, ftimes = [], []
    for t_want in times:
        k_want = int(round(t_want / dt))
        while k_done < min(k_want, len(res.t) - 1):
            t = res.t[k_done]
            x = plant.step(t, x, u_of[round(t, 9)], dt)
            k_done += 1
        specs = plant.markers(res.t[k_done], x)
        if specs:
            frames.append(specs)
            ftimes.append(t_want)
    if not frames:
        raise ValueError(f'plant {s.plant.kind!r} draws no markers')
    views = [(plane, f'{plane[0]}-{plane[1]} plane')] if plane else \
        list(VIEWS.get(s.plant.kind, ((best_plane(frames[-1]), None),)))
    plt = pyplot()
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch
    # earlier times fainter, over a range wide enough to tell three or four apart
    alphas = [1.0] if len(frames) == 1 else list(np.linspace(0.25, 1.0, len(frames)))
    lims = [_extent(frames, pl) for pl, _ in views]
    aspect = [abs(xl[1] - xl[0]) / max(abs(yl[1] - yl[0]), 1e-12) for xl, yl in lims]
    key = list(getattr(plant, 'marker_key', lambda: [])())
    width = 12.0 if len(views) > 1 else 8.0
    stacked = len(views) == 2 and aspect[0] > 3.0      # a long side view on top, the end view below
    if stacked:
        h_top = 0.95 * width / aspect[0]
        h_bot = min(3.0, 0.45 * width / max(aspect[1], 0.3))
        fig = plt.figure(figsize=(width, h_top + h_bot + 1.9), layout='constrained')
        gs = fig.add_gridspec(2, 2, height_ratios=[h_top, h_bot], width_ratios=[1.0, 1.0])
        axes = [fig.add_subplot(gs[0, :]), fig.add_subplot(gs[1, 0])]
        key_ax = fig.add_subplot(gs[1, 1])
        key_ax.axis('off')
    else:
        ratios = [float(np.clip(r, 0.6, 3.0)) for r in aspect]
        cols = len(views) + (1 if key else 0)
        wr = ratios + ([0.45] if key else [])
        panel_h = max(0.8 * width * q / sum(wr) / r for q, r in zip(ratios, aspect))
        fig, axs = plt.subplots(1, cols, figsize=(width, float(np.clip(panel_h + 1.9, 3.8, 8.5))), squeeze=False,
                                layout='constrained', gridspec_kw={'width_ratios': wr})
        axes = list(axs[0, :len(views)])
        key_ax = axs[0, -1] if key else None
        if key_ax is not None:
            key_ax.axis('off')
    for ax, (pl, view), (xl, yl) in zip(axes, views, lims):
        for n, specs in enumerate(frames):
            draw(ax, specs, pl, alpha=alphas[n])
        ax.set_xlim(xl)
        ax.set_ylim(yl)
        ax.set_xlabel(f'{pl[0]} [m]')
        ax.set_ylabel(f'{pl[1]} [m]')
        ax.set_aspect('equal', adjustable='box')
        ax.grid(alpha=.3)
        ax.set_title(view or f'{pl[0]}-{pl[1]} plane')
    handles = [Patch(facecolor=tuple(c[:3]), edgecolor='k', lw=0.4, label=lab) for lab, c in key]
    if len(frames) > 1:
        coloured = [c for _, c in key if max(c[:3]) - min(c[:3]) > 0.2]     # not a grey: the shades show
        base = tuple(coloured[0][:3]) if coloured else (0.2, 0.2, 0.2)
        handles += [Line2D([0], [0], color=base, alpha=a, lw=3, label=f't = {t:g} s') for t, a in zip(ftimes, alphas)]
    if handles and key_ax is not None:
        key_ax.legend(handles=handles, loc='center left', fontsize=8, frameon=False,
                      title='colour key' + (' (earlier times fainter)' if len(frames) > 1 else ''), title_fontsize=8)
    elif handles:
        axes[0].legend(handles=handles, loc='best', fontsize=8)
    note = getattr(plant, 'marker_note', lambda: '')()
    if not note and 'marker_exaggeration' in getattr(plant, 'params', {}):
        note = f'drawn detail magnified {plant.params["marker_exaggeration"]:g}x (marker_exaggeration)'
    head = (f'{name}: the plant\'s markers at t = ' + ', '.join(f'{t:g}' for t in times) + ' s '
            '(world frame, equal scale in metres)')
    fig.suptitle('\n'.join(textwrap.fill(x, int(width * 12.5)) for x in [head] + ([note] if note else [])))
    Path(png).parent.mkdir(parents=True, exist_ok=True)
    files = []
    save_png(fig, png, files)
    return files[0]


def add_arguments(p):
    p.add_argument('scenario', help='scenario name (config/scenarios/) or path')
    p.add_argument('--times', nargs='+', type=non_negative('s'), default=[0.0], help='simulated times to draw [s]')
    p.add_argument('--png', required=True, help='output PNG path')
    p.add_argument('--plane', choices=tuple(PLANES), help='projection plane (default: the widest)')
    p.add_argument('--exaggeration', type=positive(), metavar='X',
                   help="magnification of the drawn detail (the plant's marker_exaggeration: train deflections, "
                        'four-bar clearance; default: the scenario\'s)')


def run(args) -> int:
    print(f'wrote {draw_scenario(args.scenario, args.times, args.png, args.plane, args.exaggeration)}')
    return 0
