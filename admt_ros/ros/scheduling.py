"""SCHED_FIFO for a real-time node's process, with a guard that gives it back (no rclpy).

On two cores a 1 kHz plant, its controller, their DDS threads and a bag writer share the CPU
with whatever else runs; under the normal scheduler a due step waits for a core now and then
(docs/graph.md, "Real-time scheduling"). ros2_control's controller_manager asks for
``SCHED_FIFO`` priority 50 for its loop thread for the same reason. Here every thread of the
process is set (the executor's and Fast DDS's: a state or command waits in a DDS receive thread
as much as in the executor), and threads started later inherit it.

A FIFO thread that never sleeps keeps its core from every normal task (with the kernel's RT
throttling off, as ``/proc/sys/kernel/sched_rt_runtime_us`` = period on this VM, for good), so
:meth:`Scheduling.check` watches the process's CPU: more than :data:`CPU_GUARD` of one core over
a :data:`GUARD_WINDOW_S` window (a plant that cannot keep up, catching up for ever) and every
thread goes back to the normal scheduler, said once. Refused (no ``RLIMIT_RTPRIO``, not
Linux): normal scheduling, said once. :attr:`Scheduling.state` is what the nodes report.
"""
from __future__ import annotations

import errno
import os
import time

#: a FIFO process using more than this share of one core over GUARD_WINDOW_S goes back to normal
CPU_GUARD = 0.9
GUARD_WINDOW_S = 1.0


def _threads() -> list[int]:
    try:
        return [int(t) for t in os.listdir('/proc/self/task')]
    except OSError:
        return [0]


def _set_all(policy: int, priority: int) -> None:
    for tid in _threads():
        try:
            os.sched_setscheduler(tid, policy, os.sched_param(priority))
        except ProcessLookupError:      # a thread that ended meanwhile
            pass


class Scheduling:
    """The scheduling of this process: ``request(priority)`` once, ``check()`` from the loop.

    :attr:`state`: ``'normal'`` (not asked), ``'SCHED_FIFO <p>'``, ``'normal (SCHED_FIFO <p>
    refused: <why>)'`` or ``'normal (SCHED_FIFO <p> given back at <wall> s: <why>)'``."""

    def __init__(self, clock=time.monotonic, cpu=time.process_time):
        self.priority = 0
        self.state = 'normal'
        self.fifo = False
        self._clock, self._cpu = clock, cpu
        self._window = None
        self._t0 = None

    def request(self, priority: int) -> str | None:
        """Ask for SCHED_FIFO ``priority`` (1-99) for every thread; None, or why it was refused."""
        self.priority = int(priority)
        if self.priority <= 0:
            return None
        if not hasattr(os, 'sched_setscheduler') or not os.path.isdir('/proc/self/task'):
            why = 'not supported on this system'
        else:
            try:
                _set_all(os.SCHED_FIFO, self.priority)
                why = None
            except PermissionError:
                why = ('not permitted (RLIMIT_RTPRIO; see docs/graph.md, "Real-time scheduling", for the '
                       'limits.conf line)')
            except OSError as exc:
                why = errno.errorcode.get(exc.errno, str(exc))
        if why is not None:
            self.state = f'normal (SCHED_FIFO {self.priority} refused: {why})'
            return why
        self.fifo = True
        self.state = f'SCHED_FIFO {self.priority}'
        self._t0 = self._clock()
        self._window = (self._t0, self._cpu())
        return None

    def check(self) -> str | None:
        """From the node's loop: None, or why FIFO was just given back (said once)."""
        if not self.fifo:
            return None
        now = self._clock()
        w0, c0 = self._window
        if now - w0 < GUARD_WINDOW_S:
            return None
        c = self._cpu()
        share = (c - c0) / (now - w0)
        self._window = (now, c)
        if share <= CPU_GUARD:
            return None
        why = f'the process used {share:.0%} of a core over {now - w0:.1f} s (more than {CPU_GUARD:.0%})'
        self.give_back(why)
        return why

    def give_back(self, why: str) -> None:
        if not self.fifo:
            return
        _set_all(os.SCHED_OTHER, 0)
        self.fifo = False
        self.state = f'normal (SCHED_FIFO {self.priority} given back at {self._clock() - self._t0:.1f} s: {why})'
