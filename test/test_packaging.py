"""The package builds with colcon as ros.ament_python and lands where `ros2 run` looks."""
import os
import shutil
import subprocess
import sys
from pathlib import Path
from xml.etree import ElementTree

import pytest

ROOT = Path(__file__).resolve().parents[1]
NODES = ['continuum_plant', 'prr3_plant', 'fourbar_plant', 'train_plant', 'smbsc_controller', 'fl_controller',
         'fuzzy_controller', 'bag_recorder', 'bag_player', 'analysis_node']


def _colcon():
    exe = Path(sys.executable).with_name('colcon')
    return str(exe) if exe.exists() else shutil.which('colcon')


def test_manifest_is_format_3_ament_python_with_the_runtime_dependencies():
    root = ElementTree.parse(ROOT / 'package.xml').getroot()
    assert root.get('format') == '3'
    assert root.find('export/build_type').text == 'ament_python'
    deps = {e.text for e in root.findall('exec_depend')}
    for d in ('rclpy', 'std_msgs', 'sensor_msgs', 'geometry_msgs', 'trajectory_msgs', 'rosgraph_msgs',
              'diagnostic_msgs', 'visualization_msgs', 'python3-numpy', 'python3-scipy'):
        assert d in deps
    from catkin_pkg.package import parse_package
    pkg = parse_package(str(ROOT / 'package.xml'))   # rejects e.g. an invalid maintainer e-mail
    pkg.validate()
    assert (ROOT / 'resource' / 'admt_ros').is_file()


@pytest.mark.skipif(_colcon() is None, reason='colcon not installed')
def test_colcon_build_installs_every_node_where_ros2_run_finds_it(tmp_path):
    env = dict(os.environ, PATH=f'{Path(sys.executable).parent}{os.pathsep}{os.environ.get("PATH", "")}')
    listed = subprocess.run([_colcon(), 'list', '--base-paths', str(ROOT)], capture_output=True, text=True,
                            env=env, cwd=tmp_path, timeout=120)
    assert listed.returncode == 0, listed.stderr
    assert listed.stdout.split() == ['admt_ros', str(ROOT), '(ros.ament_python)']
    b = subprocess.run([_colcon(), '--log-base', str(tmp_path / 'log'), 'build', '--base-paths', str(ROOT),
                        '--build-base', str(tmp_path / 'build'), '--install-base', str(tmp_path / 'install')],
                       capture_output=True, text=True, env=env, cwd=tmp_path, timeout=300)
    assert b.returncode == 0, b.stdout + b.stderr
    inst = tmp_path / 'install' / 'admt_ros'
    for node in NODES:
        exe = inst / 'lib' / 'admt_ros' / node
        assert exe.is_file() and os.access(exe, os.X_OK), node
    assert (inst / 'share' / 'ament_index' / 'resource_index' / 'packages' / 'admt_ros').is_file()
    assert (inst / 'share' / 'admt_ros' / 'package.xml').is_file()
    assert (inst / 'share' / 'admt_ros' / 'config' / 'scenarios' / 'continuum_circle_smbsc.yaml').is_file()


def test_every_params_file_reaches_its_node_in_any_namespace():
    """A key 'continuum_plant:' would not match /continuum/continuum_plant under --params-file."""
    import yaml
    for path in sorted((ROOT / 'config').glob('*.yaml')):
        data = yaml.safe_load(path.read_text())
        for key, section in data.items():
            assert key == '/**' or key.startswith('/**/'), f'{path.name}: key {key!r}'
            assert 'ros__parameters' in section, path.name


def test_params_file_applies_to_a_namespaced_node(ros_domain, tmp_path):
    import rclpy
    from rclpy.context import Context

    from admt_ros.ros.plant_node import PlantNode
    text = (ROOT / 'config' / 'continuum.yaml').read_text().replace('rod_length: 0.2', 'rod_length: 0.33')
    assert 'rod_length: 0.33' in text
    (tmp_path / 'c.yaml').write_text(text)
    ctx = Context()
    rclpy.init(context=ctx, domain_id=ros_domain,
               args=['x', '--ros-args', '--params-file', str(tmp_path / 'c.yaml'),
                     '-p', 'mass:=[0.3, 0.15, 0.15, 0.1]'])
    try:
        node = PlantNode('continuum', context=ctx)   # namespace /continuum
        assert node.get_fully_qualified_name() == '/continuum/continuum_plant'
        assert node.model.params['rod_length'] == 0.33              # from the file
        assert node.model.params['mass'][0] == 0.3                  # -p overrides the file
        node.destroy_node()
    finally:
        rclpy.shutdown(context=ctx)
