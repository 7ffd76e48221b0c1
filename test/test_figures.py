"""Each command writes its figures: the expected files, each a real PNG of non-trivial size
(a test cannot judge looks; docs/figures.md lists every figure and what it shows)."""
from pathlib import Path

import matplotlib.image as mpimg
import pytest

from admt_ros.cli import main

BAGS = Path(__file__).resolve().parents[1] / 'bags'


def _check(d, names, min_kb=15):
    d = Path(d)
    for n in names:
        p = d / n
        assert p.exists(), f'{n} not written; have {sorted(x.name for x in d.glob("*.png"))}'
        assert p.stat().st_size > min_kb * 1024, f'{n}: {p.stat().st_size} B'
        img = mpimg.imread(p)
        assert img.shape[0] >= 300 and img.shape[1] >= 500, (n, img.shape)
        assert img[..., :3].std() > 0.02, f'{n} is blank'


@pytest.mark.parametrize('bag,names', [
    ('continuum_circle_smbsc', ['tracking_continuum_joint_states.png', 'tracking_continuum_end_effector.png',
                                'effort_continuum_effort_command.png']),
    ('prr3_rehab_fuzzy', ['tracking_prr3_joint_states.png', 'tracking_prr3_platform.png',
                          'effort_prr3_effort_command.png']),
    ('fourbar_clearance', ['fourbar_phase.png', 'fourbar_contact.png', 'fourbar_spectrum.png']),
    ('train_passenger', ['sperling_train_imu_centre_vertical.png', 'sperling_train_imu_front_lateral.png']),
])
def test_analyze_writes_its_figures(tmp_path, bag, names):
    assert main(['analyze', str(BAGS / bag), '--plots', str(tmp_path), '--quiet']) == 0
    _check(tmp_path, names)


def test_synth_writes_linkage_and_structural_error(tmp_path):
    assert main(['synth', 'fourbar', '--plots', str(tmp_path)]) == 0
    _check(tmp_path, ['synth_4pp.png', 'synth_5pp.png'])


@pytest.mark.parametrize('scenario,times', [('train_passenger', ['1']), ('prr3_rehab_fuzzy', ['0', '0.3'])])
def test_draw_two_views(tmp_path, scenario, times):
    png = tmp_path / 'd.png'
    assert main(['draw', scenario, '--times', *times, '--png', str(png)]) == 0
    img = mpimg.imread(png)
    assert img.shape[1] > 1.2 * img.shape[0]          # two views: side by side, or a long one above the other
    _check(tmp_path, ['d.png'], min_kb=10)


def test_markers_show_what_the_drawing_promises():
    import numpy as np
    from admt_ros.models.prr3 import Prr3Robot
    from admt_ros.models.train import TrainPlant
    r = Prr3Robot()
    x = np.concatenate([r.inverse_kinematics(0.35, 0.0, 0.3), np.zeros(3)])
    arrow = [m for m in r.markers(0.0, x) if m.kind == 'arrow']
    (a,) = arrow
    d = a.points[1] - a.points[0]
    assert np.degrees(np.arctan2(d[0], d[2])) == pytest.approx(np.degrees(0.3), abs=1.0) or \
        np.degrees(np.arctan2(-d[0], d[2])) == pytest.approx(np.degrees(0.3), abs=1.0)
    p1, p50 = TrainPlant(marker_exaggeration=1.0), TrainPlant(marker_exaggeration=50.0)
    xs = np.zeros(2 * p1.n)
    xs[p1.joint_names.index('carbody_z')] = 0.01
    z1 = p1.markers(0.0, xs)[0].points[0][2]
    z50 = p50.markers(0.0, xs)[0].points[0][2]
    assert z50 - p50.carbody.cog[2] == pytest.approx(50 * (z1 - p1.carbody.cog[2]))


def test_short_fourbar_bag_names_the_missing_poincare_map(tmp_path, capsys):
    # the 0.5 s sample bag holds less than two drive periods: no map, and a note that says so
    assert main(['analyze', str(BAGS / 'fourbar_clearance'), '--plots', str(tmp_path), '--quiet']) == 0
    err = capsys.readouterr().err
    assert 'fourbar_poincare.png not written' in err and 'at least 2' in err
    assert not (tmp_path / 'fourbar_poincare.png').exists()


def test_tracking_panels_and_labels():
    import numpy as np
    from admt_ros.analysis.plots import _tracking_figure, panel_groups, panel_label, pyplot
    # four signals of a body: two panels of two (never 3 + 1), each labelled by its signals or quantity
    g = panel_groups(['s1', 's2', 's3', 's4', 'theta1', 'theta2', 'theta3', 'theta4'])
    assert [len(i) for _, _, i in g] == [2, 2, 2, 2] and [u for _, u, _ in g] == ['m', 'm', 'rad', 'rad']
    assert panel_label(g[0][0], 'm', ['s1', 's2']) == 's1, s2'
    assert panel_label('slider', 'm', ['slider_1', 'slider_2']) == 'slider position'
    assert panel_label('carbody', 'rad', ['carbody_roll']) == 'carbody angle'
    plt = pyplot()
    names = ['carbody_y', 'carbody_z', 'carbody_roll', 'bogie1_y', 'bogie1_roll']
    t = np.linspace(0, 1, 50)
    a = np.sin(np.outer(t, np.arange(1, 6)))
    # a set point: one panel per body and unit, two per row, no repeated error column
    fig = _tracking_figure(plt, 'set point', t, a, np.zeros_like(a), a, names)
    assert sum(ax.get_visible() for ax in fig.axes) == 4 and len(fig.axes) == 4
    plt.close(fig)
    # a moving reference: the error column beside every panel
    fig = _tracking_figure(plt, 'moving', t, a, a + 0.1 * t[:, None], -0.1 * np.tile(t[:, None], 5), names)
    assert len(fig.axes) == 8 and all(len(ax.lines) >= 1 for ax in fig.axes)
    plt.close(fig)


def test_sweep_heat_maps_share_one_scale():
    from matplotlib.colors import LogNorm
    from admt_ros.sweep.plots import _heat_norm, _log_scale
    n = _heat_norm([6e-9, 1e-7, 2.5e-5, None])
    assert isinstance(n, LogNorm) and n.vmin == 6e-9 and n.vmax == 2.5e-5
    n = _heat_norm([3.7e6, 3.84e6, 1.2e6])
    assert not isinstance(n, LogNorm) and (n.vmin, n.vmax) == (1.2e6, 3.84e6)
    assert _log_scale([13, 1900]) and not _log_scale([13, 370]) and not _log_scale([-1.0, 500.0])


@pytest.mark.parametrize('scenario', ['train_passenger', 'train_freight', 'fourbar_clearance', 'fourbar_ideal',
                                      'prr3_rehab_fuzzy', 'continuum_circle_smbsc'])
def test_drawing_colour_key_names_every_colour_the_markers_use(scenario):
    """`admt-ros draw`'s colour key (the plant's marker_key) is the markers' own colours, each
    named once; the four-bar journal's modes are keyed though only one shows at a time."""
    import numpy as np
    from admt_ros.core import scenario as scn
    plant = scn.build(scn.load(scenario))[0]
    x = np.asarray(plant.initial_state(), float)
    used = {tuple(round(c, 3) for c in m.color[:3]) for m in plant.markers(0.0, x)}
    key = {tuple(round(c, 3) for c in col[:3]): lab for lab, col in plant.marker_key()}
    assert used <= set(key), (used - set(key))
    assert len(key) == len(plant.marker_key())          # no colour keyed twice under two names
