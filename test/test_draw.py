"""admt-ros draw: a PNG of each plant's MarkerArray drawing, without RViz."""
import numpy as np
import pytest

from admt_ros.analysis.draw import best_plane, draw_scenario
from admt_ros.core.interfaces import MarkerSpec


@pytest.mark.parametrize('scenario', ['continuum_circle_smbsc', 'prr3_rehab_fuzzy', 'fourbar_clearance',
                                      'train_passenger'])
def test_every_plant_draws(tmp_path, scenario):
    import matplotlib.image as mpimg
    png = draw_scenario(scenario, [0.0, 0.05], str(tmp_path / 'm.png'))
    img = mpimg.imread(png)
    assert img.shape[0] > 100 and img.shape[1] > 100
    assert img[..., :3].std() > 0.01        # not a blank canvas


def test_best_plane_follows_the_points():
    xz = MarkerSpec('a', 0, 'line_strip', np.array([[0, 0, 0], [1, 0, 2.0]]))
    xy = MarkerSpec('a', 0, 'line_strip', np.array([[0, 0, 0], [1, 2.0, 0]]))
    assert best_plane([xz]) == 'xz' and best_plane([xy]) == 'xy'
