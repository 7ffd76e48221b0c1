"""Console-script entry points: one per node (``ros2 run admt_ros <node>``)."""
from __future__ import annotations


def _plant(kind):
    def main(argv=None):
        from .plant_node import main as run
        return run(kind, argv)
    main.__name__ = f'{kind}_plant'
    return main


def _controller(kind):
    def main(argv=None):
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
