"""Console-script entry points: one per node (``ros2 run admt_ros <node>``)."""
from __future__ import annotations

import os
import sys


def skip_coverage_import():
    """numba imports ``coverage`` whenever it is installed (for its JIT coverage support), and
    colcon-core brings it into the runtime venv through pytest-cov: 0.1-0.3 s of every node's
    start (0.6 s under load). A process that coverage does not measure blocks that import (numba
    catches the ImportError); under coverage (already imported, or ``COVERAGE_PROCESS_START`` /
    pytest-cov's ``COV_CORE_SOURCE`` set) nothing changes."""
    if 'coverage' in sys.modules or os.environ.get('COVERAGE_PROCESS_START') or os.environ.get('COV_CORE_SOURCE'):
        return
    sys.modules['coverage'] = None          # `import coverage` raises ImportError


def _plant(kind):
    def main(argv=None):
        from ..core.timeline import mark
        mark('node: main')
        skip_coverage_import()
        from .plant_node import main as run
        return run(kind, argv)
    main.__name__ = f'{kind}_plant'
    return main


def _controller(kind):
    def main(argv=None):
        from ..core.timeline import mark
        mark('node: main')
        skip_coverage_import()
        from .controller_node import main as run
        return run(kind, argv)
    main.__name__ = f'{kind}_controller'
    return main


continuum_plant = _plant('continuum')
prr3_plant = _plant('prr3')
fourbar_plant = _plant('fourbar')
train_plant = _plant('train')

smbsc_controller = _controller('smbsc')
fl_controller = _controller('fl')
fuzzy_controller = _controller('fuzzy')


def bag_recorder(argv=None):
    skip_coverage_import()
    from .recorder import main
    return main(argv)


def bag_player(argv=None):
    from .player import main
    return main(argv)


def analysis_node(argv=None):
    from .analysis_node import main
    return main(argv)


def foxglove_server(argv=None):
    from .foxglove_server import main
    return main(argv)


def __getattr__(name):
    """``<kind>_plant`` / ``<kind>_controller`` of a kind a plugin registered ($ADMT_ROS_PLUGINS):
    the harness starts such nodes as ``python -c 'from admt_ros.ros.entry import <name>'``."""
    from ..core import registry
    for suffix, table, make in (('_plant', 'PLANTS', _plant), ('_controller', 'CONTROLLERS', _controller)):
        if name.endswith(suffix):
            registry.load_plugins()
            kind = name[:-len(suffix)]
            if kind in getattr(registry, table):
                return make(kind)
    raise AttributeError(name)
