"""docs/guide/extend.md works as written: its files are written out of the page, the new plant
and law registered through $ADMT_ROS_PLUGINS, validated, run in batch and as a ROS graph (the
nodes in their own processes, so the plugin reaches them), and the PD law refuses another plant."""
import os
import re
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml

from admt_ros.cli import main
from admt_ros.core import registry
from admt_ros.core import scenario as scn
from admt_ros.core.params import ParameterError

ROOT = Path(__file__).resolve().parents[1]
GUIDE = ROOT / 'docs' / 'guide' / 'extend.md'


def guide_files() -> dict:
    """{relative path: text} of every fenced block whose first line is `# file: PATH`."""
    out = {}
    for body in re.findall(r'```(?:python|yaml)\n(.*?)```', GUIDE.read_text(), re.S):
        first, _, rest = body.partition('\n')
        m = re.match(r'# file: (\S+)$', first)
        if m:
            out[m.group(1)] = rest
    return out


@pytest.fixture
def plugin(tmp_path, monkeypatch):
    files = guide_files()
    assert {'mylab/pendulum.py', 'mylab/pd.py', 'mylab/admt_plugin.py', 'pendulum_pd.yaml'} <= set(files)
    for rel, text in files.items():
        (tmp_path / rel).parent.mkdir(parents=True, exist_ok=True)
        (tmp_path / rel).write_text(text)
    (tmp_path / 'mylab' / '__init__.py').write_text('')
    monkeypatch.chdir(tmp_path)
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.setenv('PYTHONPATH', os.pathsep.join([str(tmp_path), str(ROOT), os.environ.get('PYTHONPATH', '')]))
    monkeypatch.setenv(registry.PLUGINS_ENV, 'mylab.admt_plugin')
    saved = dict(registry.PLANTS), dict(registry.CONTROLLERS), set(registry._plugins_loaded)
    yield tmp_path
    registry.PLANTS.clear(), registry.PLANTS.update(saved[0])
    registry.CONTROLLERS.clear(), registry.CONTROLLERS.update(saved[1])
    registry._plugins_loaded.clear(), registry._plugins_loaded.update(saved[2])
    for m in [m for m in sys.modules if m == 'mylab' or m.startswith('mylab.')]:
        del sys.modules[m]


def test_the_guide_adds_a_plant_and_a_law(plugin, capsys):
    assert main(['validate', 'pendulum_pd.yaml', 'pendulum_fl.yaml']) == 0
    out = capsys.readouterr().out
    assert 'ok: scenario pendulum_pd: pendulum + pd, reference constant' in out and 'pendulum + fl' in out
    pd = scn.run_batch(scn.load('pendulum_pd.yaml'))
    fl = scn.run_batch(scn.load('pendulum_fl.yaml'))
    th = float(pd.q[-1, 0])
    assert abs(20.0 * (1.0 - th) - 9.81 * 0.5 * np.sin(th)) < 1e-3      # PD: gravity leaves m g l sin / kp
    assert abs(fl.q[-1, 0] - 1.0) < 1e-4                                 # FL cancels it through the model
    # the PD law on another plant: one line naming its gains
    arm = {'plant': 'continuum', 'controller': 'pd', 'reference': {'kind': 'constant', 'params': {'position': [0.1]}}}
    with pytest.raises(ParameterError, match="'kp': the pd law has no default gains for this plant: give kp, kd"):
        scn.build(scn.parse(arm, 'arm'))


def test_the_guide_plant_runs_as_a_ros_graph(plugin, capfd, ros_domain):
    assert main(['run', 'pendulum_pd.yaml', '--duration', '0.2', '--compare-batch', '--domain-id', str(ros_domain),
                 '--json', 'run.json']) == 0
    out = capfd.readouterr().out
    assert out.startswith('ran pendulum_pd: pendulum + pd') and 'max |q_graph - q_batch| = 0,' in out, out
    rec = yaml.safe_load((plugin / 'run.json').read_text())
    assert set(rec['returncodes']) == {'pendulum_plant', 'pd_controller'} and rec['samples'] == 201
