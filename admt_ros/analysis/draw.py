"""Pictures of a plant's MarkerArray drawing without RViz: the MarkerSpecs a plant publishes
on <ns>/markers, projected onto the plane the mechanism moves in (matplotlib, PNG).

    admt-ros draw continuum_circle_smbsc --times 0 0.5 2 --png out/continuum.png
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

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
        w = max(0.5, 200.0 * float(s.scale[0]))
        if s.kind == 'line_strip':
            ax.plot(pts[:, i], pts[:, j], '-', color=col, lw=w)
        elif s.kind == 'line_list':
            for a, b in zip(pts[0::2], pts[1::2]):
                ax.plot([a[i], b[i]], [a[j], b[j]], '-', color=col, lw=w)
        elif s.kind == 'arrow' and len(pts) >= 2:
            ax.annotate('', xy=(pts[1, i], pts[1, j]), xytext=(pts[0, i], pts[0, j]),
                        arrowprops={'arrowstyle': '->', 'color': col})
        elif s.kind in ('sphere_list', 'points'):
            ax.plot(pts[:, i], pts[:, j], 'o', color=col, ms=4)
        elif s.kind == 'cube':     # axis-aligned box of the marker's scale (rotation ignored)
            from matplotlib.patches import Rectangle
            c = pts[0]
            ax.add_patch(Rectangle((c[i] - s.scale[i] / 2, c[j] - s.scale[j] / 2), s.scale[i], s.scale[j],
                                   facecolor=col, edgecolor='none'))
        elif s.kind in ('sphere', 'cylinder'):   # a disc of the marker's x-scale diameter
            from matplotlib.patches import Circle
            ax.add_patch(Circle((pts[0, i], pts[0, j]), s.scale[0] / 2, facecolor=col, edgecolor='none'))
            ax.plot(pts[:, i], pts[:, j], '.', color=col, ms=1)


def draw_scenario(name: str, times, png: str, plane: str | None = None) -> str:
    from ..core import scenario as scn
    from ..core.sim import simulate
    from .plots import pyplot, save_png
    s = scn.load(name)
    plant, ctrl, ref = scn.build(s)
    times = sorted(float(t) for t in times)
    res = simulate(plant, ctrl, ref, duration=max(times[-1], plant.default_dt), dt=s.dt, record_outputs=False)
    # re-run to each time to get the full state (the result holds measured joints only)
    x = np.array(plant.initial_state(), float)
    dt = res.t[1] - res.t[0] if len(res.t) > 1 else (s.dt or plant.default_dt)
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(7, 6))
    k_done = 0
    u_of = {round(t, 9): u for t, u in zip(res.t, res.u)}
    drawn = 0
    used = plane
    for n, t_want in enumerate(times):
        k_want = int(round(t_want / dt))
        while k_done < min(k_want, len(res.t) - 1):
            t = res.t[k_done]
            x = plant.step(t, x, u_of[round(t, 9)], dt)
            k_done += 1
        specs = plant.markers(res.t[k_done], x)
        if not specs:
            continue
        used = used or best_plane(specs)
        draw(ax, specs, used, alpha=0.35 + 0.65 * (n + 1) / len(times))
        drawn += 1
    pl = used or 'xz'
    ax.set_xlabel(f'{pl[0]} [m]')
    ax.set_ylabel(f'{pl[1]} [m]')
    ax.set_aspect('equal', adjustable='datalim')
    ax.grid(alpha=.3)
    ax.set_title(f'{name}: markers at t = ' + ', '.join(f'{t:g}' for t in times) + ' s (later = darker)')
    Path(png).parent.mkdir(parents=True, exist_ok=True)
    files = []
    save_png(fig, png, files, dpi=100)
    if drawn == 0:
        raise ValueError(f'plant {s.plant.kind!r} draws no markers')
    return files[0]


def add_arguments(p):
    p.add_argument('scenario', help='scenario name (config/scenarios/) or path')
    p.add_argument('--times', nargs='+', type=float, default=[0.0], help='simulated times to draw [s]')
    p.add_argument('--png', required=True, help='output PNG path')
    p.add_argument('--plane', choices=tuple(PLANES), help='projection plane (default: the widest)')


def run(args) -> int:
    print(f'wrote {draw_scenario(args.scenario, args.times, args.png, args.plane)}')
    return 0
