"""`admt-ros warmup [SCENARIO ...]`: compile and cache, once, the numba kernels the nodes use.

The plants and laws compile their kernels on first use and cache them beside the sources
(``__pycache__``, numba's ``cache=True``). A fresh install (a copying ``colcon build``, a new
clone) has an empty cache, so the first start of each node would spend 20-60 s compiling. This
command makes the calls a node makes at start-up (the plant's step, outputs, markers and
diagnostics; the reference and the law) and five steps of its batch path (the compiled closed
loops of ``reproduce``, ``run --compare-batch`` and the sweeps) for every shipped scenario, or
the ones named, and says what it compiled; afterwards nodes start in about a second. Without
scenario names it also compiles the batch kernels of the ``reproduce`` commands and options
that no shipped scenario selects (the continuum's ``integrator: rk4``, the four-bar's
compiled run, the train's block runs with and without wheel-rail creep, the 3PRR's forward
kinematics, the synthesis's path tracker): 20-25 s of CPU a user's first ``reproduce`` or
``synth`` would otherwise spend.
``ros2 run admt_ros admt-ros warmup`` runs it from a colcon install.
"""
from __future__ import annotations

import time


def add_arguments(p):
    p.add_argument('scenarios', nargs='*', metavar='SCENARIO',
                   help='scenario names or paths (default: every shipped scenario, config/scenarios/)')


def warm_up(s) -> None:
    """What the plant and controller nodes of scenario ``s`` call at start-up, once, and five
    steps of its batch path."""
    import numpy as np

    from .core import scenario as scn
    plant, ctrl, ref = scn.build(s)
    dt = s.dt or plant.default_dt
    x0 = np.array(plant.initial_state(), float)
    u0 = np.zeros(len(plant.input_names))
    q0, qd0 = plant.measure(x0)
    plant.step(0.0, x0.copy(), u0, dt)
    # the node's step path: the state's arrays written into its message template (float64 vectors)
    plant.step_into(0.0, x0.copy(), u0, dt, dt, np.zeros(len(q0)), np.zeros(len(qd0)),
                    np.zeros(len(plant.joint_efforts(0.0, x0, u0))))
    plant.outputs(0.0, x0)
    plant.markers(0.0, x0)
    plant.diagnostics(0.0, x0)
    if ctrl is not None and ref is not None:
        r0 = ref(0.0)
        ctrl.compute(0.0, np.array(r0.q, float), np.array(r0.qd, float), r0)
    scn.run_batch(s.with_overrides(duration=5 * dt))


def warm_up_batch_options() -> list[str]:
    """The batch kernels no shipped scenario's nodes or batch path compile: what the reproduce
    commands, the sweeps and the non-default options call. Returns what it warmed."""
    import numpy as np

    from .models.continuum import ContinuumArm
    from .models.fourbar import FourBarPlant
    from .models.train import TrainPlant
    arm = ContinuumArm(integrator='rk4')
    arm.step(0.0, arm.initial_state(), np.zeros(len(arm.input_names)), 1e-3)
    FourBarPlant(configuration='clearance').run(0.002)        # reproduce fourbar, the sweeps
    TrainPlant().simulate_fast(0.01)                            # reproduce train
    TrainPlant(wheelset_model='creep').simulate_fast(0.01)      # reproduce hunting
    from .models.prr3 import Prr3Robot
    robot = Prr3Robot()                                         # reproduce prr3: forward kinematics
    q = robot.inverse_kinematics(0.35, 0.0, 0.2)
    robot.forward_kinematics(q[9:12], guess=q)
    from .synthesis import freudenstein as fr
    from .synthesis import hcm              # synth: the path tracker (one complex version, real homotopies too)
    system = hcm.FreudensteinSystem(np.radians(fr.PAPER_PSI_DEG[:4]), np.radians(fr.PAPER_PHI_DEG[:4]))
    aux = hcm.Aux(hcm.parse_aux(hcm.DEFAULT_AUX[4], 4), 4)
    hcm.continuation(system, aux, np.ones((2, 4)), hcm.fan(2), dt=0.25)
    return ['continuum integrator rk4', 'four-bar batch run', 'train block runs (track-following, creep)',
            '3PRR forward kinematics', 'synthesis path tracker']


def run(args) -> int:
    from .core import scenario as scn
    names = args.scenarios or scn.list_scenarios()
    print(f'admt-ros warmup: compiling the numba kernels of {len(names)} scenarios once (cached beside the '
          'sources; later node starts load them)', flush=True)
    t_all = time.monotonic()
    for name in names:
        t0 = time.monotonic()
        warm_up(scn.load(name))
        print(f'  {name}: {time.monotonic() - t0:.1f} s', flush=True)
    if not args.scenarios:
        t0 = time.monotonic()
        what = warm_up_batch_options()
        print(f'  {", ".join(what)}: {time.monotonic() - t0:.1f} s', flush=True)
    print(f'admt-ros warmup: done in {time.monotonic() - t_all:.1f} s', flush=True)
    return 0
