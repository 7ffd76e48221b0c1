"""ros/caller_log.py: our nodes' loggers write the same /rosout record as rclpy's (name, level,
message, the caller's function, file and line) without rclpy's per-call stack inspection."""
import inspect
import time

import pytest

rclpy = pytest.importorskip('rclpy')

from rcl_interfaces.msg import Log  # noqa: E402
from rclpy.node import Node  # noqa: E402

from admt_ros.ros.caller_log import CallerLogger, CallerLogging  # noqa: E402


class _Node(CallerLogging, Node):
    pass


def _line_of(fn, text):
    src, first = inspect.getsourcelines(fn)
    return first + next(i for i, ln in enumerate(src) if text in ln)


def _say(node):
    node.get_logger().info('hello from _say')
    node.get_logger().warning('careful from _say')
    for _ in range(3):
        node.get_logger().info('once from _say', once=True)     # rclpy's filter path: logged once
    node.get_logger().debug('not shown: below the level')


def test_records_name_the_caller_like_rclpy(ros_domain):
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor
    ctx = Context()
    rclpy.init(context=ctx, domain_id=ros_domain)
    node = _Node('caller_log_probe', context=ctx)
    watch = rclpy.create_node('caller_log_watch', context=ctx)
    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(watch)
    got = []
    watch.create_subscription(Log, '/rosout', lambda m: got.append(m) if m.name == 'caller_log_probe' else None,
                              rclpy.qos.QoSProfile(depth=50, reliability=rclpy.qos.ReliabilityPolicy.RELIABLE,
                                                   durability=rclpy.qos.DurabilityPolicy.TRANSIENT_LOCAL))
    try:
        assert isinstance(node.get_logger(), CallerLogger) and node.get_logger() is node.get_logger()
        end = time.monotonic() + 10
        while not watch.count_publishers('/rosout') and time.monotonic() < end:
            time.sleep(0.02)
        _say(node)
        end = time.monotonic() + 30
        while len(got) < 3 and time.monotonic() < end:
            ex.spin_once(timeout_sec=0.05)
        time.sleep(0.2)
        ex.spin_once(timeout_sec=0.05)
    finally:
        ex.shutdown()
        node.destroy_node()
        watch.destroy_node()
        rclpy.shutdown(context=ctx)
    assert [(m.msg, m.level) for m in got] == [('hello from _say', Log.INFO), ('careful from _say', Log.WARN),
                                              ('once from _say', Log.INFO)]
    for m, text in zip(got, ['hello from', 'careful from', "'once from"]):
        assert (m.function, m.file, m.line) == ('_say', __file__, _line_of(_say, text)), m
