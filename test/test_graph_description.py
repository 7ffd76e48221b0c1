"""The graph description without kernels (issue 23 item 4): ``core.graph.build`` takes the
plant's outputs and the reference's task outputs from ``output_kinds`` / ``task_kinds``
instead of evaluating them, so the CLI can describe a graph (and start its nodes) without
loading numba. What the plants and references state must be what they publish."""
import subprocess
import sys

import numpy as np
import pytest

from admt_ros.core import graph
from admt_ros.core import scenario as scn

SCENARIOS = sorted(p.stem for p in scn.config_dir().joinpath('scenarios').glob('*.yaml'))


@pytest.mark.parametrize('name', SCENARIOS)
def test_stated_output_kinds_are_the_published_ones(name):
    s = scn.load(name)
    plant = scn.build_plant(s)
    x0 = np.asarray(plant.initial_state(), float)
    published = {k: o.kind for k, o in plant.outputs(0.0, x0).items()}
    assert plant.output_kinds() == published
    x1 = plant.step(0.0, x0.copy(), np.zeros(len(plant.input_names)), plant.default_dt)
    assert {k: o.kind for k, o in plant.outputs(plant.default_dt, x1).items()} == published
    g = graph.build(s)
    assert g.outputs == published
    ref = scn.build_reference(s, plant)
    if ref is not None:
        assert ref.task_kinds() == {k: o.kind for k, o in ref(0.0).task.items()}
        assert ref.task_kinds() == {k: o.kind for k, o in ref(min(0.5, s.duration)).task.items()}
        assert g.task_refs == ref.task_kinds()


def test_a_plant_without_stated_kinds_is_evaluated():
    """A plugin plant that does not override output_kinds: the default evaluates its outputs."""
    from admt_ros.core.interfaces import Output, PlantModel

    class Plugin(PlantModel):
        joint_names = ('q',)

        def initial_state(self):
            return np.zeros(2)

        def outputs(self, t, x):
            return {'tip': Output('point', np.zeros(3))}
    assert Plugin().output_kinds() == {'tip': 'point'}


def test_continuum_integrators_agree_with_the_kernels():
    from admt_ros.models import continuum, continuum_kernels
    assert continuum.INTEGRATORS == continuum_kernels.INTEGRATORS
    assert continuum.tip is continuum_kernels.tip          # the old names still resolve


@pytest.mark.parametrize('name', ['continuum_circle_smbsc', 'continuum_point_to_point_fuzzy',
                                  'fourbar_clearance_compliant'])
def test_describing_a_graph_loads_no_numba(name):
    """What `admt-ros run` does before and while its nodes start: the scenario, the law's class
    (its gain check), the plant's default dt and the whole graph description."""
    code = ('import sys; from admt_ros.core import graph, registry, scenario as scn; '
            f's = scn.load({name!r}); registry.controller_class(s.controller.kind) if s.controller else None; '
            'registry.plant_class(s.plant.kind).default_dt; g = graph.build(s); '
            'print(sorted(m for m in ("numba", "scipy.linalg") if m in sys.modules), len(g.topics))')
    p = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True, timeout=120)
    assert p.returncode == 0, p.stderr
    loaded, n = p.stdout.split(']')
    assert loaded + ']' == '[]', p.stdout
    assert int(n) > 4


def test_the_laws_load_their_kernels_where_they_are_built():
    from admt_ros.control import fl, law_kernels, smbsc
    assert smbsc.min_eigenvalue is law_kernels.min_eigenvalue and fl.fl_law is law_kernels.fl_law
    with pytest.raises(AttributeError):
        smbsc.no_such_name
    s = scn.load('continuum_circle_smbsc')
    law = scn.build_controller(s)
    ref = scn.build_reference(s, scn.build_plant(s))(0.0)
    assert np.all(np.isfinite(law.compute(0.0, np.full(8, 0.3), np.zeros(8), ref)))
