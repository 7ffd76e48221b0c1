"""Compile, once and before the pytest workers start, the numba kernels only the tests call.

`admt-ros warmup` compiles what the nodes, the batch paths and the reproduce commands call. A few
tests call inner kernels directly (the 3PRR's constraint Jacobians and Eq. 7 as printed, the
continuum's reference RK4 and its fast mass matrix), and numba compiles each such entry point
on its first call: 20-30 s of CPU on a fresh clone, inside one pytest worker while the others
wait for the cores. `make test` runs this file after the warmup (cached beside the sources,
like the warmup's kernels; a second run loads them in about a second). The calls have the
argument types the tests use, since numba compiles one version per signature.
"""
from __future__ import annotations

import time

import numpy as np


def main() -> int:
    t0 = time.monotonic()
    from admt_ros.models import continuum as C
    from admt_ros.models import prr3_kernels as K
    from admt_ros.models.prr3 import Prr3Robot
    robot = Prr3Robot()
    q = robot.inverse_kinematics(0.35, 0.0, 0.2)
    K.paper_constraints(q, robot.prm)
    K.paper_jacobian(q, robot.prm)
    K.jacobian(q, q, robot.prm, False)
    K.jacobian(q, np.zeros(12), robot.prm, True)
    arm = C.ContinuumArm()
    x = np.r_[arm.initial_state()]
    C.rk4_advance(0.0, x, np.zeros(8), 1e-3, 1, arm._dist, arm._ton, arm._toff, *arm._arr, arm._g, arm._damp)
    n = 2
    args = [np.full(n, 0.2), np.full(n, 1.5e-3), np.full(n, 2.0), np.full(n, 0.15), np.full(n, 2.0), np.full(n, 2.0),
            np.full(n, 2.0), 9.81, True]
    C.mass_bias_jacobian(np.zeros(2 * n), np.zeros(2 * n), *args)
    print(f'test/warm_kernels.py: the kernels only tests call are compiled ({time.monotonic() - t0:.1f} s)', flush=True)
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
