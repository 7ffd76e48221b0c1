"""Continuum benchmarks (JSON on stdout).

* batch real-time factor of case 3 with SMBSC at the shipped 10 kHz control rate and at 1 kHz
  (the 1 kHz loop diverges on Table 1's plant, docs/continuum.md: its cost per simulated second
  is measured over the first 0.8 s, before the divergence);
* lockstep steps per second, plant and controller in two processes (console scripts);
* cost of one evaluation of I, C, G (compiled kernel, and through the Python model method).
"""
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from admt_ros.core import scenario as scn  # noqa: E402
from admt_ros.core.sim import simulate  # noqa: E402
from admt_ros.models.continuum import mass_bias  # noqa: E402


def batch_rtf(dt, duration):
    s = scn.load('continuum_circle_smbsc')
    plant, ctrl, ref = scn.build(s)
    simulate(plant, ctrl, ref, duration=10 * dt, dt=dt)          # compile / warm up
    t0 = time.perf_counter()
    res = simulate(plant, ctrl, ref, duration=duration, dt=dt, record_outputs=False)
    wall = time.perf_counter() - t0
    return {'control_rate_hz': round(1 / dt), 'sim_time_s': float(res.t[-1]), 'wall_s': wall,
            'real_time_factor': float(res.t[-1]) / wall, 'steps_per_s': (len(res) - 1) / wall,
            'diverged': res.error is not None}


def icg_cost(n=20000):
    s = scn.load('continuum_circle_smbsc')
    plant = scn.build_plant(s)
    q = np.array([-1, 0.8, 1.2, 0.3, 0.5, 0.1, 0.2, 0.7])
    qd = np.linspace(-1, 1, 8)
    m, I, k1, s0, k2, c1, c2 = plant._arr
    mass_bias(q, qd, m, I, k1, s0, k2, c1, c2, 9.81, True)
    t0 = time.perf_counter()
    for _ in range(n):
        mass_bias(q, qd, m, I, k1, s0, k2, c1, c2, 9.81, True)
    kern = (time.perf_counter() - t0) / n * 1e6
    t0 = time.perf_counter()
    for _ in range(n):
        plant.mass_bias(q, qd)
    meth = (time.perf_counter() - t0) / n * 1e6
    # inside the compiled integrator: one RK4 stage = I, C, G + Cholesky solve, no dispatch
    from admt_ros.models.continuum import rk4_advance
    x = np.concatenate([q, qd])
    args = (np.zeros(8), 0.0, 0.0, m, I, k1, s0, k2, c1, c2, 9.81, True)
    rk4_advance(0.0, x, np.zeros(8), 1e-3, 8, *args)
    nsub, reps = 8, 2000
    t0 = time.perf_counter()
    for _ in range(reps):
        rk4_advance(0.0, x, np.zeros(8), 1e-3, nsub, *args)
    stage = (time.perf_counter() - t0) / reps / (4 * nsub) * 1e6
    return {'kernel_us': kern, 'model_method_us': meth, 'rk4_stage_in_compiled_loop_us': stage}


def lockstep_two_processes(duration=2.0, dt=1e-4):
    """Plant and SMBSC controller as console scripts; the plant reports its own step rate."""
    import rclpy
    from rclpy.context import Context
    from rclpy.experimental import EventsExecutor
    from diagnostic_msgs.msg import DiagnosticArray

    from admt_ros.harness import graph_spec, node_command, ros_domain, write_params_file
    from admt_ros.ros.msgs import QOS

    s = scn.load('continuum_circle_smbsc').with_overrides(duration=duration, dt=dt)
    spec = graph_spec(s, collect=False)
    spec.plant_node_params['diagnostics_period'] = duration
    tmp = Path(tempfile.mkdtemp())
    with ros_domain() as dom:
        env = dict(os.environ, ROS_DOMAIN_ID=str(dom))
        procs = []
        for name, params in (('smbsc_controller', spec.controller_params),
                             ('continuum_plant', {**spec.plant_params, **spec.plant_node_params})):
            pf = write_params_file(tmp / f'{name}.yaml', name, params)
            procs.append(subprocess.Popen(node_command(name) + ['--ros-args', '--params-file', str(pf), '-r',
                                                                f'__ns:={spec.ns}'], env=env,
                                          stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL))
        ctx = Context()
        rclpy.init(context=ctx, domain_id=dom)
        node = rclpy.create_node('bench_listener', context=ctx)
        got = []
        node.create_subscription(DiagnosticArray, '/diagnostics', got.append, QOS)
        ex = EventsExecutor(context=ctx)
        ex.add_node(node)
        while procs[1].poll() is None:
            ex.spin_once(timeout_sec=0.1)
        end = time.monotonic() + 0.5
        while time.monotonic() < end:
            ex.spin_once(timeout_sec=0.05)
        procs[0].terminate()
        procs[0].wait(10)
        ex.shutdown()
        node.destroy_node()
        rclpy.shutdown(context=ctx)
    final = [dict((kv.key, kv.value) for kv in m.status[0].values) for m in got if m.status[0].message == 'finished']
    vals = final[-1] if final else {}
    return {'sim_time_s': duration, 'control_rate_hz': round(1 / dt), 'steps': int(vals.get('steps', 0)),
            'wall_s': float(vals.get('wall_s', 'nan')), 'steps_per_s': float(vals.get('steps_per_wall_s', 'nan')),
            'goal_steps_per_s': 1000}


def main():
    out = {'benchmark': 'continuum',
           'batch_case3_smbsc_10khz': batch_rtf(1e-4, 3.0),
           'batch_case3_smbsc_1khz': batch_rtf(1e-3, 0.8),
           'icg_eval': icg_cost(),
           'lockstep_two_processes': lockstep_two_processes()}
    out['batch_case3_smbsc_1khz']['goal_real_time_factor'] = 100
    print(json.dumps(out, indent=2))


if __name__ == '__main__':
    main()
