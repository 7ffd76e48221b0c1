"""Body frame transforms of every plant (core.frames, each model's body_frames): the frames
agree with what the model draws and outputs for the same state, and compose back to it."""
import math

import numpy as np
import pytest

from admt_ros.core import registry
from admt_ros.core.frames import matrix_from_quat, quat_from_matrix, rot_x, rot_y, rot_z, tree, world_poses


def test_tree_round_trip():
    rng = np.random.default_rng(3)
    R = [rot_z(a) @ rot_y(b) @ rot_x(c) for a, b, c in rng.uniform(-3, 3, (3, 3))]
    poses = {'a': (rng.normal(size=3), R[0]), 'b': (rng.normal(size=3), R[1]), 'c': (rng.normal(size=3), R[2])}
    frames = tree(poses, {'a': 'world', 'b': 'a', 'c': 'b'})
    assert [(f.parent, f.child) for f in frames] == [('world', 'a'), ('a', 'b'), ('b', 'c')]
    back = world_poses(frames)
    for k, (p, Rk) in poses.items():
        np.testing.assert_allclose(back[k][0], p, atol=1e-12)
        np.testing.assert_allclose(back[k][1], Rk, atol=1e-12)
    for Rk in R + [rot_x(math.pi), rot_y(math.pi), rot_z(math.pi)]:
        np.testing.assert_allclose(matrix_from_quat(quat_from_matrix(Rk)), Rk, atol=1e-12)


def _poses(model, t, x):
    q, _ = model.measure(x)
    frames = model.body_frames(t, q)
    assert len({f.child for f in frames}) == len(frames)
    for f in frames:
        assert abs(np.linalg.norm(f.rotation) - 1.0) < 1e-12 and all(map(math.isfinite, f.translation))
    return world_poses(frames)


def test_continuum_links_at_the_masses_and_the_tip():
    m = registry.plant_class('continuum')()
    x = m.initial_state()
    x[:8] = [0.21, 0.19, 0.16, 0.14, 0.3, -0.2, 0.25, 0.1]
    w = _poses(m, 0.0, x)
    spheres = next(s for s in m.markers(0.0, x) if s.kind == 'sphere_list').points
    for i in range(4):
        np.testing.assert_allclose(w[f'link_{i + 1}'][0], spheres[i], atol=1e-12)
    ex, ez, th = m.end_effector(x[:8])
    np.testing.assert_allclose(w['link_4'][0], [ex, 0.0, ez], atol=1e-12)
    np.testing.assert_allclose(w['link_4'][1] @ [0, 0, 1], [math.sin(th), 0, math.cos(th)], atol=1e-12)


def test_fourbar_loop_closes_in_the_frames():
    m = registry.plant_class('fourbar')(configuration='ideal')
    l1, l2, l3, l4 = m.lengths
    for th2 in (0.1, 0.7, 1.3):
        th3, th4 = m.loop_closure(th2)
        x = m.initial_state()
        x[:3] = th2, th3, th4
        w = _poses(m, 0.0, x)
        J = w['coupler_link'][0] + w['coupler_link'][1] @ [l3, 0, 0]
        C = w['rocker_link'][0] + w['rocker_link'][1] @ [l4, 0, 0]
        np.testing.assert_allclose(J, C, atol=1e-12)
        np.testing.assert_allclose(w['crank_link'][1] @ [l2, 0, 0], w['coupler_link'][0], atol=1e-12)


def test_prr3_platform_and_legs_from_the_sliders_alone():
    from admt_ros.models import prr3_kernels as K
    from admt_ros.models.prr3 import P_WORLD
    m = registry.plant_class('prr3')()
    x = m.initial_state()
    w = _poses(m, 0.0, x)
    out = m.outputs(0.0, x)['platform'].values
    np.testing.assert_allclose(w['platform_link'][0], out[:3], atol=1e-9)
    np.testing.assert_allclose(w['platform_link'][1], matrix_from_quat(out[3:]), atol=1e-9)
    B = (P_WORLD @ K.platform_points(x[:12], m.prm).T).T
    for i in range(3):
        p, R = w[f'leg_{i + 1}_link']
        np.testing.assert_allclose(p + R @ [0, 0, m.params['l']], B[i], atol=1e-9)


def test_train_frames_are_the_drawn_bodies():
    m = registry.plant_class('train')()
    x = m.initial_state()
    x[:m.n] = np.random.default_rng(1).normal(scale=1e-3, size=m.n)
    t = 0.4
    w = _poses(m, t, x)
    marks = m.markers(t, x)
    bodies = [s for s in marks if s.ns == 'bodies']
    assert len(w) - 1 == len(marks)                   # every drawn body has its frame (+ world)
    for s, (name, (p, R)) in zip(bodies, [(k, v) for k, v in w.items() if k != 'world']):
        np.testing.assert_allclose(p, s.points[0], atol=1e-12)
        np.testing.assert_allclose(R, matrix_from_quat(s.orientation), atol=1e-9)


@pytest.mark.parametrize('kind', sorted(registry.PLANTS))
def test_every_plant_has_frames(kind):
    m = registry.plant_class(kind)()
    w = _poses(m, 0.0, m.initial_state())
    assert len(w) >= 5
