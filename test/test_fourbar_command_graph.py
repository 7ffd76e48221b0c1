"""The four-bar crank driven through the ROS graph by position commands (drive: command)."""
import time

import numpy as np

from admt_ros.models.fourbar import FourBarPlant


def test_position_commands_over_the_graph_match_the_batch_steps(ros_domain):
    import rclpy
    from rclpy.context import Context
    from rclpy.experimental import EventsExecutor
    from rclpy.parameter import Parameter
    from sensor_msgs.msg import JointState

    from admt_ros.ros.msgs import QOS, stamp_ns
    from admt_ros.ros.plant_node import PlantNode

    profile = FourBarPlant(configuration='clearance_compliant')
    n_steps, dt = 60, 1e-3
    ctx = Context()
    rclpy.init(context=ctx, domain_id=ros_domain)
    try:
        plant = PlantNode('fourbar', context=ctx, parameter_overrides=[
            Parameter('configuration', value='clearance_compliant'), Parameter('drive', value='command'),
            Parameter('duration', value=n_steps * dt), Parameter('dt', value=dt),
            Parameter('wait_for_subscribers', value=1)])
        talker = rclpy.create_node('crank_commander', context=ctx)
        pub = talker.create_publisher(JointState, '/fourbar/effort_command', QOS)
        states = []

        def answer(msg):           # a position command: the Eq. 19 crank angle at the next instant
            states.append(msg)
            t_ns = stamp_ns(msg.header.stamp)
            cmd = JointState(name=['crank'], position=[profile.crank_angle(t_ns * 1e-9 + dt)])
            cmd.header.stamp = msg.header.stamp
            pub.publish(cmd)
        talker.create_subscription(JointState, '/fourbar/joint_states', answer, QOS)
        ex = EventsExecutor(context=ctx)
        ex.add_node(plant)
        ex.add_node(talker)
        end = time.monotonic() + 60
        while not plant.finished and time.monotonic() < end:
            ex.spin_once(timeout_sec=0.02)
        assert plant.finished and plant.error is None
        last = int(round(n_steps * dt * 1e9))
        end = time.monotonic() + 10            # let the final state reach the commander
        while not any(stamp_ns(m.header.stamp) == last for m in states) and time.monotonic() < end:
            ex.spin_once(timeout_sec=0.02)
        assert plant.counts['steps'] == n_steps and plant.counts['rejected_commands'] == 0
        ex.shutdown()
        plant.destroy_node()
        talker.destroy_node()
    finally:
        rclpy.shutdown(context=ctx)
    # the same commands stepped in batch give the same crank, coupler and rocker
    model = FourBarPlant(configuration='clearance_compliant', drive='command')
    x = model.initial_state()
    by_stamp = {}
    for m in states:
        by_stamp.setdefault(stamp_ns(m.header.stamp), m)
    for k in range(n_steps + 1):
        q, _ = model.measure(x)
        assert np.allclose(np.asarray(by_stamp[k * 1_000_000].position), q, rtol=0, atol=1e-12)
        if k < n_steps:
            x = model.step(k * dt, x, np.array([profile.crank_angle((k + 1) * dt)]), dt)
    assert abs(q[0] - profile.crank_angle(n_steps * dt)) < 1e-12
