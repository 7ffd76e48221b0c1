"""The three pure interfaces every plant, reference and control law implements.

Nothing here imports rclpy. The generic ROS nodes (``admt_ros.ros``) and the batch
simulator (``admt_ros.core.sim``) only talk to these interfaces, so a new plant or
controller plugs into both by subclassing and registering (``admt_ros.core.registry``).

Conventions (see docs/conventions.md):

* SI units everywhere (m, rad, s, N, N·m); REP 103 frames: ``world`` is x forward,
  y left, z up; planar mechanisms live in the x-z plane (continuum arm) or x-y plane
  (four-bar, 3PRR platform plane) as documented per model.
* Time is integer nanoseconds on the wire; ``t = t_ns * 1e-9`` everywhere, so the batch
  path and the ROS graph feed bit-identical floats to the same functions.
* The state ``x`` is a flat float64 array private to the model; ``measure`` maps it to
  the published joint positions/velocities, in the order of ``joint_names``.
* ``u`` is the effort vector in the order of ``input_names`` (held constant over a
  control period: zero-order hold).
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import ClassVar, Mapping, Sequence

import numpy as np

from .params import Param, validate


class ModelError(RuntimeError):
    """The model cannot continue (non-finite state, singular configuration...).

    The plant node reports it on diagnostics and stops stepping; it never publishes NaN.
    """


@dataclass
class MarkerSpec:
    """A drawing primitive; the plant node turns it into a visualization_msgs/Marker.

    ``kind``: 'line_strip' | 'line_list' | 'sphere_list' | 'points' | 'sphere' | 'cube'
    | 'cylinder' | 'arrow'. ``points`` is (N, 3) in metres in ``frame``; for single
    shapes ``points[0]`` is the position (and for 'arrow' the two points are the tail
    and the head). ``scale`` follows the Marker message convention (line width in x).
    ``orientation`` is a quaternion (x, y, z, w) for single shapes.
    """

    ns: str
    id: int
    kind: str
    points: np.ndarray
    scale: tuple = (0.01, 0.01, 0.01)
    color: tuple = (0.2, 0.5, 0.9, 1.0)
    orientation: tuple = (0.0, 0.0, 0.0, 1.0)
    frame: str = 'world'


@dataclass
class Output:
    """A task-space output published beside joint_states.

    ``kind`` selects the message: 'point' -> geometry_msgs/PointStamped (values x, y, z);
    'pose' -> geometry_msgs/PoseStamped (x, y, z, qx, qy, qz, qw);
    'imu' -> sensor_msgs/Imu (linear_acceleration x, y, z in m/s^2, REP 145);
    'vector' -> sensor_msgs/JointState used as a stamped named vector (names in
    ``labels``, values in ``position``).
    """

    kind: str
    values: np.ndarray
    labels: Sequence[str] = ()
    frame: str = 'world'


class Configurable:
    """Base for anything with a ``PARAMS`` tuple: validated into ``self.params``."""

    PARAMS: ClassVar[tuple[Param, ...]] = ()
    kind: ClassVar[str] = ''

    def __init__(self, **params):
        self.params = validate(self.PARAMS, params, where=self.kind or type(self).__name__)

    @classmethod
    def param_specs(cls) -> tuple[Param, ...]:
        return cls.PARAMS


class JointDynamics:
    """Fully actuated joint-space dynamics M(q) q'' + h(q, q') = u (+ d).

    Model-based controllers (SMBSC, FL) are given one of these. ``h`` collects
    Coriolis/centrifugal, damping, spring and gravity terms (the paper's C + G).
    """

    n: int

    def mass_matrix(self, q: np.ndarray) -> np.ndarray:  # (n, n)
        raise NotImplementedError

    def bias(self, q: np.ndarray, qd: np.ndarray) -> np.ndarray:  # (n,)
        raise NotImplementedError

    def mass_and_bias(self, q: np.ndarray, qd: np.ndarray):
        return self.mass_matrix(q), self.bias(q, qd)


class PlantModel(Configurable):
    """A simulated plant. Subclasses set ``kind``, ``PARAMS`` and the methods below."""

    joint_names: tuple[str, ...] = ()
    input_names: tuple[str, ...] = ()
    #: reference kind -> 'module:Class' for references specific to this plant
    REFERENCES: ClassVar[dict] = {}
    #: parameters multiplied by a controller's ``model_mass_scale`` (model mismatch)
    MASS_PARAMS: ClassVar[tuple[str, ...]] = ()
    #: default control period [s] used when a scenario does not set one
    default_dt: ClassVar[float] = 1e-3

    def initial_state(self) -> np.ndarray:
        raise NotImplementedError

    def step(self, t: float, x: np.ndarray, u: np.ndarray, dt: float) -> np.ndarray:
        """Advance the state from t to t + dt with the input u held. Returns the new state.

        Raises ModelError if the state cannot be advanced (non-finite, singular).
        """
        raise NotImplementedError

    def measure(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(positions, velocities) in the order of joint_names."""
        raise NotImplementedError

    def applied_effort(self, t: float, x: np.ndarray, u: np.ndarray) -> np.ndarray:
        """The input actually applied: one value per input, or one per joint."""
        return np.asarray(u, dtype=float)

    def input_joints(self) -> tuple[str, ...]:
        """The joint each input acts on (a ``joint_names`` entry), '' for an input that acts
        on no single joint (the train's suspension actuators).

        Default: an input named like a joint acts on it (four-bar ``crank``, 3PRR sliders);
        otherwise, when inputs and joints pair one-to-one, input i acts on joint i (the
        continuum arm's F_s1 on s1 ... F_theta4 on theta4).
        """
        names = tuple(self.joint_names)
        ins = tuple(self.input_names)
        if all(n in names for n in ins):
            return ins
        if len(ins) == len(names):
            return names
        return tuple(n if n in names else '' for n in ins)

    @property
    def needs_command(self) -> bool:
        """Whether stepping uses the command at all. A plant that needs none (the four-bar with its
        crank prescribed by Eq. 19) never waits for a controller, whatever ``wait_for_command`` says."""
        return bool(self.input_names)

    def command_names(self) -> tuple[str, ...]:
        """The names an effort_command carries, one per input (ros2_control: commands name
        the joints they drive): the actuated joint, or the input name for an input on no
        joint. ``input_names`` stay accepted as aliases (docs/conventions.md)."""
        return tuple(j or i for j, i in zip(self.input_joints(), self.input_names))

    def joint_efforts(self, t: float, x: np.ndarray, u: np.ndarray) -> np.ndarray:
        """The effort of every joint (joint_names order), as joint_states carries it.

        Each input lands on its joint (:meth:`input_joints`); unactuated joints carry zero.
        A plant some of whose inputs act on no joint publishes an empty effort unless it
        overrides this (the train maps its actuator forces onto its coordinates).
        """
        e = np.asarray(self.applied_effort(t, x, u), dtype=float)
        nq = len(self.joint_names)
        if e.size == nq:
            return e
        idx = getattr(self, '_input_joint_idx', None)
        if idx is None:
            names = list(self.joint_names)
            joints = self.input_joints()
            idx = [names.index(j) for j in joints] if all(joints) else []
            self._input_joint_idx = idx
        if idx and e.size == len(idx):
            out = np.zeros(nq)
            out[idx] = e
            return out
        return np.zeros(0)

    def step_into(self, t: float, x: np.ndarray, u: np.ndarray, dt: float, t_next: float,
                  pos: np.ndarray, vel: np.ndarray, eff: np.ndarray) -> np.ndarray:
        """:meth:`step`, with the new state's joint_states arrays written into ``pos``, ``vel``
        and ``eff`` (:meth:`measure`, and :meth:`joint_efforts` at ``t_next`` with u; an empty
        ``eff`` is left alone). The plant node passes the arrays of its message template, so
        the step and the message are one call where a plant does both in one compiled kernel
        (the continuum arm); this default composes the three. Returns the new state; raises
        what :meth:`step` raises."""
        xn = self.step(t, x, u, dt)
        q, qd = self.measure(xn)
        pos[:] = q
        vel[:] = qd
        if eff.size:
            eff[:] = self.joint_efforts(t_next, xn, u)
        return xn

    def outputs(self, t: float, x: np.ndarray) -> Mapping[str, Output]:
        """Task-space outputs, each published on ``<namespace>/<name>``."""
        return {}

    def output_kinds(self) -> dict[str, str]:
        """name -> ``Output.kind`` of every output :meth:`outputs` returns, without evaluating
        it: the graph description (``core.graph.build``, the CLI before its nodes start) then
        needs no compiled kernel. The default evaluates the outputs at the initial state; the
        shipped plants state theirs (test_graph_description checks that they agree)."""
        return {k: o.kind for k, o in self.outputs(0.0, np.asarray(self.initial_state(), float)).items()}

    def markers(self, t: float, x: np.ndarray) -> list[MarkerSpec]:
        return []

    def body_frames(self, t: float, position: np.ndarray) -> list:
        """Transforms of every body (``core.frames.FrameSpec``, URDF-style link names) from the
        joint positions of a joint_states message (``joint_names`` order) at sim time t; the
        Foxglove view publishes them (docs/foxglove.md)."""
        return []

    def diagnostics(self, t: float, x: np.ndarray) -> Mapping[str, float]:
        """Scalars for diagnostic_msgs (energy, constraint residual, contact mode...)."""
        return {}

    def joint_dynamics(self) -> JointDynamics | None:
        """Joint-space dynamics for model-based controllers, or None."""
        return None

    def compiled_loop(self, controller, reference):
        """The whole closed loop compiled, or None (the default: no compiled form).

        A plant that has one returns an object whose ``run(dt_ns=, n_steps=, x0=,
        record_outputs=, record_diagnostics=, progress=)`` gives the SimResult that
        ``core.sim.simulate`` gives for the same objects; it returns None whenever the
        controller or the reference has no compiled form (``core.sim.run`` then takes the
        Python loop).
        """
        return None


@dataclass
class RefSample:
    """Reference at one instant: joint positions/velocities/accelerations and task outputs."""

    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray
    task: Mapping[str, Output] = field(default_factory=dict)


class Reference(Configurable):
    """A reference trajectory in the joints of one plant (joint_names order).

    Constructed as ``RefClass(plant, **params)``: plant-specific references (e.g. the
    continuum circle via inverse kinematics) use the plant model's geometry. A sample is a
    function of t alone (no state kept between calls, in any order): the controller node
    samples the next period's time while the plant steps.
    """

    joint_names: tuple[str, ...] = ()

    def __init__(self, plant=None, **params):
        super().__init__(**params)
        if plant is not None:
            self.joint_names = tuple(plant.joint_names)

    def __call__(self, t: float) -> RefSample:
        raise NotImplementedError

    def task_kinds(self) -> dict[str, str]:
        """name -> ``Output.kind`` of the task references a sample carries (``RefSample.task``),
        without sampling (see ``PlantModel.output_kinds``); the default samples t = 0."""
        return {k: o.kind for k, o in self(0.0).task.items()}

    def check(self, t_end: float) -> None:
        """Raise ParameterError naming the first unreachable time/value, if any."""


class ControlLaw(Configurable):
    """u = law(t, q, q', reference). Stateful laws reset in ``reset``.

    ``needs_model``: the law is given a :class:`JointDynamics` (its own instance, built
    from the controller's ``model.*`` parameters, possibly mismatched on purpose).
    """

    needs_model: ClassVar[bool] = False
    # gains whose values only make sense for one plant (their Param default is []): a law built
    # without them refuses to start, naming them, instead of borrowing another plant's tuning
    PLANT_GAINS: ClassVar[tuple[str, ...]] = ()
    # plant kind -> {gain: value}: tuned values for a plant, the defaults on that plant only
    GAINS_FOR: ClassVar[dict] = {}

    def __init__(self, n: int, model: JointDynamics | None = None, **params):
        super().__init__(**params)
        self.n = int(n)
        self.model = model
        if self.needs_model and model is None:
            raise ValueError(f'{self.kind} needs a joint-space model of the plant')
        missing = [g for g in self.PLANT_GAINS if len(np.atleast_1d(self.params[g])) == 0]
        if missing:
            from .params import ParameterError
            known = f' (tuned defaults exist for: {", ".join(self.GAINS_FOR)})' if self.GAINS_FOR else ''
            raise ParameterError(missing[0], f'the {self.kind} law has no default gains for this plant: give '
                                 f'{", ".join(self.PLANT_GAINS)} (one value, or one per input){known}')

    @classmethod
    def params_for(cls, plant_kind: str) -> tuple[Param, ...]:
        """PARAMS with the gains tuned for ``plant_kind`` (GAINS_FOR) as their defaults."""
        import dataclasses
        tuned = cls.GAINS_FOR.get(plant_kind, {})
        return tuple(dataclasses.replace(p, default=tuned[p.name]) if p.name in tuned else p for p in cls.PARAMS)

    def reset(self) -> None:
        pass

    def compute(self, t: float, q: np.ndarray, qd: np.ndarray, ref: RefSample) -> np.ndarray:
        raise NotImplementedError
