"""admt_ros: ament_python package (colcon-buildable, pip-installable)."""
from glob import glob
import os

from setuptools import find_packages, setup

PACKAGE = 'admt_ros'

# Every node is a console script so that `ros2 run admt_ros <node>` finds it in
# lib/admt_ros (see setup.cfg) and, without ros2cli, it runs as a plain command.
NODES = [
    'continuum_plant', 'prr3_plant', 'fourbar_plant', 'train_plant',
    'smbsc_controller', 'fl_controller', 'fuzzy_controller',
    'bag_recorder', 'bag_player', 'analysis_node', 'foxglove_server',
]


def tree(src, dst_root):
    """data_files entries for every file below src, keeping sub-folders."""
    out = {}
    for path in glob(os.path.join(src, '**', '*'), recursive=True):
        if os.path.isfile(path):
            rel = os.path.relpath(os.path.dirname(path), src)
            dst = os.path.normpath(os.path.join(dst_root, rel))
            out.setdefault(dst, []).append(path)
    return sorted(out.items())


setup(
    name=PACKAGE,
    version='0.1.0',
    packages=find_packages(exclude=['test', 'test.*', 'bench']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + PACKAGE]),
        ('share/' + PACKAGE, ['package.xml']),
        ('share/' + PACKAGE + '/launch', glob('launch/*.launch.py')),
    ] + tree('config', 'share/' + PACKAGE + '/config'),
    install_requires=['setuptools'],
    zip_safe=False,
    maintainer='admt_ros developers',
    maintainer_email='admt-ros@example.com',
    description='Plants, controllers, recording and analysis reproducing five IJADMT papers.',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            f'{node} = admt_ros.ros.entry:{node}' for node in NODES
        ] + ['admt-ros = admt_ros.cli:main'],
    },
)
