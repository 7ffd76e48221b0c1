"""The plant's time modes as a pure stepper: when to step, with which command (no rclpy).

:class:`Stepper` decides; the plant node (``ros/plant_node.py``) is the adapter that feeds it
commands, clock ticks and service calls and carries out what it decides through four
callbacks: ``advance(u)`` (step the model from t_k with u; False if the step failed),
``publish()`` (publish the state t_k after a step), ``schedule(kind)`` (what the node's loop
must drive next: ``None`` nothing, ``'free_run'`` call :meth:`free_run` often, ``'realtime'``
call :meth:`tick` at :attr:`next_wake`) and ``event(name, **info)`` (log and /diagnostics
lines). The clock is any callable returning seconds (``time.monotonic``; a fake in the tests).

Modes (docs/conventions.md, "Time"):

* lockstep with a controller: a command stamped t_k steps the plant to t_{k+1}; any other
  stamp is stale (counted). While paused the command is kept, and ``~/step`` uses it. Waiting
  for commands with no controller bound (``controller_bound`` False: the commands come from
  publishers without the ``~/ready`` handshake), each command steps the plant once, whatever
  its stamp: the publisher paces the plant.
* lockstep without one: free run, as fast as the node's loop calls :meth:`free_run`.
* realtime: step k is due at start + (k + 1) dt / real_time_factor, with the latest command.
  With a bound controller a due step waits, up to ``command_wait`` periods from the last step,
  for the command answering the state t_k; one that gives up applies the older command and is
  counted (``held_commands``). A step more than one period behind its due time is late
  (``late_steps``; after the first :data:`REALTIME_GRACE_S` of sim time also
  ``late_steps_after_grace``). No valid command for ``command_timeout`` s: zero effort. With a
  controller the schedule starts with its first command (or after ``command_timeout``).
* pause / resume / step / reset in both modes.

The live ``cfg`` mapping is read at every decision, so ``real_time_factor``,
``command_wait`` and ``command_timeout`` can change while running (call :meth:`rate_changed`
after a new ``real_time_factor``).
"""
from __future__ import annotations

import time
from typing import Callable, Mapping

import numpy as np

#: the first simulated seconds of a realtime run, whose late steps are reported apart (start-up)
REALTIME_GRACE_S = 0.2
#: lockstep free run: the longest slice of steps per call before yielding to the node's loop [s]
FREE_RUN_SLICE_S = 0.005
#: realtime: the shortest slice of catch-up steps per call before yielding [s]
MIN_TICK_BUDGET_S = 0.002

#: the plant's exit status when commands under the bound controller's name cannot be attributed
#: (another publisher sends ones it never sends: an impersonator); `admt-ros run` exits with it too
IMPERSONATED_EXIT = 7

COUNTS = ('steps', 'rejected_commands', 'foreign_commands', 'stale_commands', 'late_steps',
          'late_steps_after_grace', 'held_commands', 'resets')


def _nothing(*args, **kw):
    return None


class Stepper:
    """Time-mode state and decisions of one plant (see the module doc)."""

    def __init__(self, cfg: Mapping, *, dt_ns: int, n_inputs: int, lockstep: bool, wait_cmd: bool,
                 advance: Callable[[np.ndarray], bool], publish: Callable[[], None],
                 schedule: Callable = _nothing, event: Callable = _nothing,
                 clock: Callable[[], float] = time.monotonic):
        self.cfg = cfg
        self.dt_ns = int(dt_ns)
        self.dt = self.dt_ns * 1e-9
        self.lockstep = lockstep
        self.wait_cmd = wait_cmd
        self._advance, self._publish, self._schedule, self._event = advance, publish, schedule, event
        self.clock = clock
        self.k = 0
        self.state = 'waiting'             # waiting | running | paused | done
        self.u = np.zeros(n_inputs)        # held command (applied over the next step)
        self.zero_u = np.zeros(n_inputs)
        self.counts = {k: 0 for k in COUNTS}
        self.controller_bound = False      # realtime: due steps wait for the bound controller's answer
        self.max_late = 0.0                # realtime: the largest lateness of a step [s]
        self.behind = False                # realtime: the last step was late
        self.no_cmd = False                # no valid command within command_timeout
        self.pending = None                # lockstep: a command for t_k that came while paused
        self.step_armed = False            # lockstep: ~/step waits for the command for t_k
        self.rt_commanded = False          # realtime: a command came since the start / the last reset
        self.rt_waiting = False            # realtime: waiting for it before the wall schedule starts
        self.rt_active = False             # realtime: the wall schedule runs
        self.next_wake = 0.0               # realtime: when the schedule next has work (clock s)
        self.cmd_t_ns = -1                 # stamp of the latest command (realtime: fresh when == t_k)
        self.progress_wall = self.last_cmd_wall = clock()
        self._w0 = 0.0
        self._k0 = 0

    # ------------------------------------------------------------------ derived
    @property
    def t_ns(self) -> int:
        return self.k * self.dt_ns

    @property
    def period(self) -> float:
        """Wall time per step in realtime [s]."""
        return self.dt / self.cfg['real_time_factor']

    @property
    def stepping_on_commands(self) -> bool:
        """Lockstep with a controller: every step is a command's answer."""
        return self.lockstep and self.wait_cmd

    def timed_out(self) -> bool:
        """Realtime with a controller: no valid command for command_timeout s."""
        return (self.wait_cmd and not self.lockstep and
                self.clock() - self.last_cmd_wall > self.cfg['command_timeout'])

    # ------------------------------------------------------------------ the run
    def start(self, paused: bool = False):
        """The start handshake is done: the node publishes t = 0, then calls :meth:`run` if running."""
        self.state = 'paused' if paused else 'running'
        self.progress_wall = self.last_cmd_wall = self.clock()

    def run(self):
        """Start stepping in the current mode (after start, resume, reset or a new rate)."""
        self._schedule(None)
        self.rt_active = False
        if self.stepping_on_commands:
            if self.pending is not None:
                u, self.pending = self.pending, None
                self._step(u)
        elif self.lockstep:
            self._schedule('free_run')
        elif self.wait_cmd and not self.rt_commanded:
            self.rt_waiting = True          # the schedule starts with the controller's answer to this state
        else:
            self.rt_waiting = False
            self._w0, self._k0 = self.clock(), self.k
            self.rt_active = True
            self.next_wake = self._w0 + self.period
            self._schedule('realtime')

    def stop(self):
        """Finished, failed or refused: no more steps."""
        self.state = 'done'
        self.rt_active = False

    def _step(self, u) -> bool:
        if not self._advance(u):
            return False
        self.k += 1
        self.counts['steps'] += 1
        self.progress_wall = self.clock()
        self._publish()
        return True

    # ------------------------------------------------------------------ inputs
    def on_command(self, t_ns: int, u: np.ndarray):
        """A valid command stamped ``t_ns`` (the node has checked sender, names and values)."""
        if self.state in ('waiting', 'done'):
            self.counts['stale_commands'] += 1
            return
        if self.stepping_on_commands:
            # a bound controller answers the state t_k with the stamp t_k; without one (a hand-held
            # `ros2 topic pub`, any node) each command steps once, whatever its stamp
            if self.controller_bound and t_ns != self.t_ns:
                self.counts['stale_commands'] += 1
                return
            self.u = u
            if self.state == 'paused':
                if self.step_armed:
                    self.step_armed = False
                    self._step(u)
                else:
                    self.pending = u
                return
            self._step(u)
            return
        self.u = u
        self.cmd_t_ns = t_ns
        self.last_cmd_wall = self.clock()
        if self.rt_waiting and self.state == 'running':
            self.rt_commanded = True
            self.run()
        elif self.state == 'running' and self.rt_active and t_ns == self.t_ns:
            self.tick()                     # the answer a due step waits for: step now

    def held_command(self) -> np.ndarray:
        """The command a realtime (or ~/step) step applies: the latest, or zero after a timeout."""
        if not self.wait_cmd:
            return self.u                   # commands are optional: the latest one, if any, is held
        if self.timed_out():
            if not self.no_cmd:
                self.no_cmd = True
                self._event('zero_effort', timeout=self.cfg['command_timeout'])
            return self.zero_u
        if self.no_cmd:
            self.no_cmd = False
            self._event('command_resumed')
        return self.u

    def free_run(self):
        """Lockstep without a controller: step for up to FREE_RUN_SLICE_S, then yield."""
        end = self.clock() + FREE_RUN_SLICE_S
        while self.state == 'running' and self.clock() < end:
            self._step(self.u)

    def tick(self):
        """Realtime: run every step that is due (step k at start + (k + 1) period).

        Behind schedule it catches up by stepping at once, but yields after one period of work
        (at least MIN_TICK_BUDGET_S) so commands, services and diagnostics keep being served.
        """
        if self.state != 'running' or not self.rt_active:
            return
        period = self.period
        now = start = self.clock()
        budget = max(period, MIN_TICK_BUDGET_S)
        late_now = on_time = False
        wait = self.cfg['command_wait'] * period
        c = self.counts
        while self.state == 'running':
            due = self._w0 + (self.k - self._k0 + 1) * period
            self.next_wake = due
            if now < due:
                on_time = True
                break
            if self.controller_bound and self.cmd_t_ns != self.t_ns and not self.no_cmd:
                if now < self.progress_wall + wait:
                    self.next_wake = self.progress_wall + wait
                    break                   # the answer to this state steps it (on_command), or the next tick
                c['held_commands'] += 1
                self._event('held', t=self.t_ns * 1e-9, held=c['held_commands'])
            lateness = now - due
            if lateness > self.max_late:
                self.max_late = lateness
            if lateness > period:
                late_now = True
                c['late_steps'] += 1
                if self.t_ns * 1e-9 >= REALTIME_GRACE_S:
                    c['late_steps_after_grace'] += 1
                if not self.behind:
                    self.behind = True
                    self._event('behind', t=self.t_ns * 1e-9, late=c['late_steps'])
            self._step(self.held_command())
            now = self.clock()
            if now - start > budget:
                self.next_wake = now        # yield to the loop once, then go on
                break
        if on_time and not late_now and self.behind:
            self.behind = False

    def poll(self) -> float:
        """Realtime: run the due steps; the seconds until the next one (at most 0.1), else 0.1."""
        if not self.rt_active or self.state != 'running':
            return 0.1
        if self.clock() >= self.next_wake:
            self.tick()
            if not self.rt_active or self.state != 'running':
                return 0.1
        return min(0.1, max(0.0, self.next_wake - self.clock()))

    def watch(self) -> float | None:
        """Wall-paced check (every 0.1 s): starts a realtime schedule whose controller never
        answered within command_timeout (zero effort); in lockstep with a controller returns the
        seconds without a command once they exceed command_timeout, else None."""
        timeout = self.cfg['command_timeout']
        if self.rt_waiting and self.state == 'running' and self.clock() - self.progress_wall > timeout:
            self._event('start_without_command', timeout=timeout)
            self.rt_commanded = True
            self.last_cmd_wall = self.clock() - 2 * timeout     # zero effort, said once
            self.no_cmd = True
            self.run()
        if self.state != 'running' or not self.stepping_on_commands:
            return None
        waited = self.clock() - self.progress_wall
        if waited <= timeout:
            self.no_cmd = False
            return None
        return waited

    # ------------------------------------------------------------------ services
    def pause(self):
        if self.state == 'running':
            self.state = 'paused'
            self.rt_active = False
            self._schedule(None)

    def resume(self):
        if self.state == 'paused':
            self.state = 'running'
            self.progress_wall = self.clock()
            self.run()

    def step_once(self) -> str:
        """``~/step`` while paused: 'stepped', or 'armed' (lockstep: steps when the command for t_k comes)."""
        if self.stepping_on_commands:
            if self.pending is None:
                self.step_armed = True
                return 'armed'
            u, self.pending = self.pending, None
            self._step(u)
            return 'stepped'
        self._step(self.held_command())
        return 'stepped'

    def reset(self):
        """Back to k = 0 with zero command; paused stays paused, else running. The node puts the
        model back, publishes t = 0 and then calls :meth:`run` if running."""
        was = self.state
        self.k = 0
        self.u = self.zero_u.copy()
        self.pending = None
        self.step_armed = False
        self.no_cmd = False
        self.rt_commanded = False
        self.cmd_t_ns = -1
        self.counts['resets'] += 1
        self.state = 'paused' if was == 'paused' else 'running'
        self.progress_wall = self.last_cmd_wall = self.clock()

    def rate_changed(self):
        """A new real_time_factor: re-base the wall schedule at it."""
        if self.state == 'running' and not self.lockstep:
            self.run()


def gid_hex(gid) -> str:
    """A DDS endpoint GID (16 bytes) as ``ros2 topic info -v`` prints it: ``01.0f.78.fd...``."""
    return '.'.join(f'{int(b):02x}' for b in gid)


class AnswerWatch:
    """The commands under the bound controller's name that it never sends (impersonation evidence).

    Message info carries no publisher GID here (and the EventsExecutor cannot give any), so a
    command is attributed by its ``header.frame_id`` alone; a node that copies the bound
    controller's name is told apart by what the controller does: it answers each state it
    receives once, in order (one writer's reliable samples keep their order), so within an
    episode its stamps strictly increase. A second answer to a stamp already answered, or a stamp
    older than the newest one under its name, came from somebody else.

    ``~/reset`` publishes t = 0 again: the answers still in flight from before it (stamps up to
    the newest state published then, the ``horizon``) come first, then the new episode's, which
    restart lower. So each reset allows one such drop; a stamp newer than every earlier
    episode's states proves the controller is in the newest episode, with no drop left to allow.
    Pause and ``~/step`` publish each state once, like stepping, and change nothing here.
    """

    def __init__(self):
        self.last = -1          # newest stamp seen under the bound controller's name [ns]
        self.horizon = -1       # newest state published before the last reset [ns]
        self.drops = 0          # resets whose restart of the stamps has not been seen yet

    def reset(self, published_t_ns: int):
        """The plant was reset; ``published_t_ns``: its newest state before the reset."""
        self.drops += 1
        if published_t_ns > self.horizon:
            self.horizon = published_t_ns

    def check(self, t_ns: int) -> bool:
        """A command stamped ``t_ns`` under the bound name: True if the controller cannot have sent it."""
        if t_ns > self.last:
            self.last = t_ns
            if t_ns > self.horizon:
                self.drops = 0
            return False
        if self.drops:
            self.drops -= 1
            self.last = t_ns
            return False
        return True
