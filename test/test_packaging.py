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


# pip requirement (requirements.txt) -> rosdep key in package.xml (None: not a run-time key)
PIP_TO_ROSDEP = {
    'ros-jazzy-rclpy': 'rclpy', 'ros-jazzy-common-interfaces': None,   # message packages: from the imports
    'ros-jazzy-rmw-fastrtps-cpp': None,   # the RMW comes with any ROS install (rclpy depends on one)
    'numpy': 'python3-numpy', 'scipy': 'python3-scipy', 'PyYAML': 'python3-yaml',
    'matplotlib': 'python3-matplotlib', 'tqdm': 'python3-tqdm', 'numba': 'python3-numba-pip',
    'mcap': 'python3-mcap-pip', 'zstandard': 'python3-zstandard-pip', 'lz4': 'python3-lz4-pip',
    'dask': 'python3-dask-pip', 'distributed': 'python3-distributed-pip', 'foxglove-sdk': 'python3-foxglove-sdk-pip',
    'pytest': 'python3-pytest', 'setuptools': None,   # build tool of ament_python
}
# keys package.xml may use that ros/rosdistro defines (rosdep/python.yaml, checked at commit 000730d)
ROSDISTRO_PY_KEYS = {'python3-numpy', 'python3-scipy', 'python3-yaml', 'python3-matplotlib', 'python3-tqdm',
                     'python3-pytest'}


def _manifest_deps():
    root = ElementTree.parse(ROOT / 'package.xml').getroot()
    return root, {e.text for e in root.findall('exec_depend')}, {e.text for e in root.findall('test_depend')}


def _requirements(name):
    out = []
    for line in (ROOT / name).read_text().splitlines():
        line = line.split('#', 1)[0].strip()
        if line:
            out.append(line.split('==')[0].split('>=')[0].strip())
    return out


def test_manifest_is_format_3_ament_python_and_valid():
    root, _, _ = _manifest_deps()
    assert root.get('format') == '3'
    assert root.find('export/build_type').text == 'ament_python'
    from catkin_pkg.package import parse_package
    pkg = parse_package(str(ROOT / 'package.xml'))   # rejects e.g. an invalid maintainer e-mail
    pkg.validate()
    assert (ROOT / 'resource' / 'admt_ros').is_file()


def test_every_runtime_requirement_has_a_rosdep_key_in_the_manifest():
    """rosdep can install everything requirements.txt installs with pip."""
    _, deps, tdeps = _manifest_deps()
    for req in _requirements('requirements.txt'):
        assert req in PIP_TO_ROSDEP, f'requirements.txt: {req} has no rosdep mapping in this test'
        key = PIP_TO_ROSDEP[req]
        if key is not None:
            assert key in (tdeps if req == 'pytest' else deps), f'package.xml lacks {key} (for {req})'


def test_every_imported_ros_package_is_an_exec_depend():
    import re
    _, deps, _ = _manifest_deps()
    ros_pkgs = set()
    for path in (ROOT / 'admt_ros').rglob('*.py'):
        for m in re.finditer(r'^\s*(?:from|import)\s+([a-z_]+(?:_msgs|_srvs|_interfaces)|rclpy|launch_ros|launch)\b',
                             path.read_text(), re.M):
            ros_pkgs.add(m.group(1))
    for path in (ROOT / 'launch').glob('*.py') if (ROOT / 'launch').is_dir() else ():
        for m in re.finditer(r'^\s*(?:from|import)\s+(launch_ros|launch)\b', path.read_text(), re.M):
            ros_pkgs.add(m.group(1))
    assert {'rclpy', 'sensor_msgs', 'diagnostic_msgs'} <= ros_pkgs, sorted(ros_pkgs)   # the scan works
    missing = sorted(ros_pkgs - deps)
    assert not missing, f'imported but not in package.xml: {missing}'


def test_every_python_key_resolves_in_rosdistro_or_our_rosdep_file():
    import yaml
    _, deps, tdeps = _manifest_deps()
    ours = yaml.safe_load((ROOT / 'rosdep' / 'admt_ros.yaml').read_text())
    for key in sorted(k for k in deps | tdeps if k.startswith('python3-')):
        if key in ROSDISTRO_PY_KEYS:
            continue
        assert key in ours, f'{key}: neither a checked rosdistro key nor defined in rosdep/admt_ros.yaml'
        for os_name in ('ubuntu', 'debian'):
            assert ours[key][os_name]['pip']['packages'], f'{key}: no pip rule for {os_name}'
    unused = set(ours) - deps - tdeps
    assert not unused, f'rosdep/admt_ros.yaml defines keys package.xml does not use: {sorted(unused)}'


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
    assert (inst / 'share' / 'admt_ros' / 'launch' / 'scenario.launch.py').is_file()     # ros2 launch admt_ros ...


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
