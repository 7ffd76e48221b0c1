"""Shared pytest fixtures: an isolated, localhost-only ROS domain per test."""
import os

import pytest

os.environ.setdefault('MPLBACKEND', 'Agg')
os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
# before any participant exists in this process (Fast DDS reads the profile once): discovery
# in 0.1-0.4 s instead of ~2 s (config/fastdds_localhost.xml)
os.environ.setdefault('FASTRTPS_DEFAULT_PROFILES_FILE',
                      os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), 'config',
                                   'fastdds_localhost.xml'))

# Nodes a test made and did not destroy keep their context's DDS participant, and their names
# on the graph, for the rest of this worker's life, even after rclpy.shutdown(context) (an
# AnalysisNode and a BagPlayer left so were still listed 30 s later): a later test drawing the
# same domain from the pool then sees a foreign graph (it did: "ROS_DOMAIN_ID 40 already has
# admt_ros nodes running: /bag_player", beside two CPU burners). Every node is registered here;
# after each test those whose context was shut down are destroyed.
import weakref  # noqa: E402

_NODES = weakref.WeakSet()
try:
    from rclpy.node import Node as _Node

    _node_init = _Node.__init__

    def _registered_init(self, *args, **kwargs):
        _node_init(self, *args, **kwargs)
        _NODES.add(self)
    _Node.__init__ = _registered_init
except ImportError:                 # no rclpy: the ROS tests skip themselves
    pass


@pytest.fixture(autouse=True)
def _destroy_nodes_left_by_the_test():
    yield
    for node in list(_NODES):
        try:
            if not node.context.ok():
                _NODES.discard(node)
                node.destroy_node()
        except Exception:           # noqa: BLE001 - destroyed already
            pass


@pytest.fixture(autouse=True)
def _restore_environ():
    """The process environment as the test found it. distributed's LocalCluster writes
    OMP_NUM_THREADS=1, OPENBLAS_NUM_THREADS=1, MKL_NUM_THREADS=1, MALLOC_TRIM_THRESHOLD_ and
    PYTHONHASHSEED into its parent's os.environ to pass them to its workers, and leaves them there
    (test_sweep's Dask test). Every later subprocess of that pytest worker inherited them: the
    colcon workspace's environment (test/ros2_ws.py) took them in, its launched train plant ran
    OpenBLAS on one thread while the same run in the worker's own process used two, and their
    matrix exponentials, and so the recorded states, differed in the last bits
    (test_ros2_tools' launch test failed once so)."""
    before = dict(os.environ)
    yield
    if dict(os.environ) != before:
        os.environ.clear()
        os.environ.update(before)


@pytest.fixture
def ros_domain():
    """Hold a fresh ROS_DOMAIN_ID (lock-file pool) for the test; yields the id."""
    from admt_ros.harness import ros_domain as _domain
    with _domain() as domain_id:
        yield domain_id


@pytest.fixture(scope='session')
def ros2_ws(tmp_path_factory):
    """One `colcon build --symlink-install` of this checkout, shared by every test that runs the
    real ros2 tools (test/ros2_ws.py); skips with one line where the tools are not installed."""
    from ros2_ws import Workspace, tools_missing
    why = tools_missing()
    if why:
        pytest.skip(why)
    ws = Workspace(tmp_path_factory.mktemp('colcon_ws')).build()
    yield ws
    left = ws.daemons()
    for pid in left:                  # started by these tests: stopped, then reported
        os.kill(pid, 15)
    assert not left, f'ros2 daemons left running by the ros2 tests (pids {left}): a verb ran without --no-daemon'
