"""The plant's time modes alone (admt_ros.ros.stepping.Stepper): a fake clock, no ROS, no model."""
import sys

import numpy as np
import pytest

from admt_ros.ros.stepping import REALTIME_GRACE_S, Stepper

DT_NS = 1_000_000           # 1 ms


class Clock:
    def __init__(self):
        self.t = 100.0

    def __call__(self):
        return self.t


class Harness:
    """The adapter's side: records steps, publications, schedules and events."""

    def __init__(self, lockstep, wait_cmd, rtf=1.0, command_wait=2.0, command_timeout=0.5, step_cost=0.0,
                 fail_at=None):
        self.clock = Clock()
        self.cfg = {'real_time_factor': rtf, 'command_wait': command_wait, 'command_timeout': command_timeout}
        self.steps, self.published, self.schedules, self.events = [], [], [], []
        self.step_cost, self.fail_at = step_cost, fail_at
        self.s = Stepper(self.cfg, dt_ns=DT_NS, n_inputs=2, lockstep=lockstep, wait_cmd=wait_cmd,
                         advance=self.advance, publish=self.publish, schedule=self.schedules.append,
                         event=lambda name, **kw: self.events.append(name), clock=self.clock)

    def advance(self, u):
        if self.fail_at is not None and self.s.k == self.fail_at:
            self.s.stop()
            return False
        self.steps.append((self.s.k, np.array(u)))
        self.clock.t += self.step_cost
        return True

    def publish(self):
        self.published.append(self.s.k)

    def started(self, paused=False):
        self.s.start(paused)
        if not paused:
            self.s.run()
        return self.s


def test_stepping_module_imports_no_rclpy():
    import subprocess
    code = 'import sys, admt_ros.ros.stepping; sys.exit(1 if "rclpy" in sys.modules else 0)'
    assert subprocess.run([sys.executable, '-c', code], timeout=120).returncode == 0


# ---------------------------------------------------------------------------- lockstep
def test_lockstep_steps_on_the_command_for_t_k_and_counts_stale_ones():
    h = Harness(lockstep=True, wait_cmd=True)
    h.s.controller_bound = True                                       # a controller answers each state
    s = h.started()
    assert h.schedules == [None] and s.state == 'running'          # nothing to drive: commands step it
    s.on_command(0, np.array([1.0, 2.0]))
    assert s.k == 1 and h.published == [1] and np.array_equal(h.steps[0][1], [1.0, 2.0])
    s.on_command(0, np.array([9.0, 9.0]))                             # the answer to t_0 again: stale
    s.on_command(5 * DT_NS, np.array([9.0, 9.0]))                     # from the future: stale
    assert s.k == 1 and s.counts['stale_commands'] == 2
    s.on_command(DT_NS, np.array([3.0, 4.0]))
    assert s.k == 2 and s.counts['steps'] == 2
    h.clock.t += 100.0                                                # wall time alone never steps lockstep
    assert s.poll() == 0.1 and s.k == 2


def test_lockstep_without_a_bound_controller_steps_once_per_command_whatever_its_stamp():
    """`ros2 topic pub -r 10` (stamp 0, no ~/ready): each command steps the plant once."""
    h = Harness(lockstep=True, wait_cmd=True)
    s = h.started()
    for i in range(3):
        s.on_command(0, np.array([1.0, float(i)]))
    assert s.k == 3 and s.counts['stale_commands'] == 0 and [u[1] for _, u in h.steps] == [0.0, 1.0, 2.0]
    s.pause()
    s.on_command(0, np.array([5.0, 5.0]))                            # paused: kept for ~/step or resume
    assert s.k == 3 and s.step_once() == 'stepped' and s.k == 4


def test_lockstep_pause_keeps_the_command_and_step_uses_it():
    h = Harness(lockstep=True, wait_cmd=True)
    s = h.started(paused=True)
    assert s.state == 'paused'
    s.on_command(0, np.array([1.0, 1.0]))
    assert s.k == 0 and s.pending is not None                        # kept, not applied
    assert s.step_once() == 'stepped' and s.k == 1 and s.pending is None
    assert s.step_once() == 'armed' and s.k == 1                     # no command for t_1 yet
    s.on_command(DT_NS, np.array([2.0, 2.0]))
    assert s.k == 2 and not s.step_armed
    s.on_command(2 * DT_NS, np.array([3.0, 3.0]))                    # paused, not armed: kept
    assert s.k == 2
    s.resume()                                                       # resume applies the kept command
    assert s.state == 'running' and s.k == 3
    assert [k for k, _ in h.steps] == [0, 1, 2]


def test_lockstep_without_a_controller_free_runs_in_slices():
    h = Harness(lockstep=True, wait_cmd=False, step_cost=0.001)
    s = h.started()
    assert h.schedules == [None, 'free_run']
    s.free_run()
    assert s.k == 5                                                   # 5 ms slice at 1 ms per step
    s.pause()
    s.free_run()
    assert s.k == 5 and h.schedules[-1] is None


def test_lockstep_watch_reports_the_wait_past_command_timeout():
    h = Harness(lockstep=True, wait_cmd=True, command_timeout=0.5)
    s = h.started()
    h.clock.t += 0.4
    assert s.watch() is None
    h.clock.t += 0.2
    assert s.watch() == pytest.approx(0.6)
    s.on_command(0, np.zeros(2))
    assert s.watch() is None


def test_a_failed_step_stops_without_counting_or_publishing():
    h = Harness(lockstep=True, wait_cmd=True, fail_at=1)
    s = h.started()
    s.on_command(0, np.zeros(2))
    s.on_command(DT_NS, np.zeros(2))
    assert s.k == 1 and s.counts['steps'] == 1 and h.published == [1] and s.state == 'done'
    s.on_command(DT_NS, np.zeros(2))
    assert s.counts['stale_commands'] == 1


# ---------------------------------------------------------------------------- realtime
def test_realtime_steps_when_due_with_the_latest_command():
    h = Harness(lockstep=False, wait_cmd=False)
    s = h.started()
    assert h.schedules == [None, 'realtime'] and s.next_wake == pytest.approx(100.001)
    assert s.poll() == pytest.approx(0.001) and s.k == 0            # not due yet
    s.on_command(0, np.array([5.0, 6.0]))                            # optional commands: held
    h.clock.t += 0.0011
    s.poll()
    assert s.k == 1 and np.array_equal(h.steps[0][1], [5.0, 6.0])
    h.clock.t += 0.0006
    assert s.poll() == pytest.approx(0.0003) and s.k == 1
    assert s.counts['late_steps'] == 0 and not s.behind


def test_realtime_counts_late_steps_and_yields_while_catching_up():
    h = Harness(lockstep=False, wait_cmd=False, step_cost=0.0007)
    s = h.started()
    h.clock.t += 0.010                                               # 10 periods behind
    s.tick()
    # one tick works for at most max(period, 2 ms), then yields: three 0.7 ms steps
    assert s.k == 3 and s.next_wake == h.clock.t
    assert s.counts['late_steps'] == 3 and s.behind and h.events == ['behind']
    assert s.counts['late_steps_after_grace'] == 0                  # t < REALTIME_GRACE_S
    for _ in range(50):
        s.tick()
    assert s.k >= 10 and s.clock() < s.next_wake                     # caught up
    s.tick()
    h.clock.t = s.next_wake
    s.tick()
    assert not s.behind                                              # an on-time step clears it
    assert s.max_late > 0.009


def test_late_steps_after_the_grace_time_are_counted_apart():
    h = Harness(lockstep=False, wait_cmd=False)
    s = h.started()
    grace_steps = int(round(REALTIME_GRACE_S / 1e-3))
    h.clock.t += (grace_steps + 2) * 1e-3 + 0.0005
    for _ in range(grace_steps + 10):
        s.tick()
    late = s.counts['late_steps']
    assert late > grace_steps and s.counts['late_steps_after_grace'] == late - grace_steps


def test_realtime_with_a_controller_starts_with_its_first_command_and_waits_for_answers():
    h = Harness(lockstep=False, wait_cmd=True, command_wait=2.0)
    s = h.started()
    s.controller_bound = True
    assert s.rt_waiting and not s.rt_active                        # the schedule waits for the first command
    h.clock.t += 0.05
    assert s.poll() == 0.1 and s.k == 0
    s.on_command(0, np.array([1.0, 0.0]))
    assert s.rt_active and s.k == 0                                 # schedule starts now: step 0 due in 1 ms
    h.clock.t += 0.001
    s.poll()
    assert s.k == 1
    # step 1 due at +1 ms, but no answer to t_1 yet: it waits up to command_wait periods from the last step
    h.clock.t += 0.001
    s.poll()
    assert s.k == 1 and s.next_wake == pytest.approx(s.progress_wall + 0.002)
    s.on_command(DT_NS, np.array([2.0, 0.0]))                       # the answer steps it at once
    assert s.k == 2 and np.array_equal(h.steps[-1][1], [2.0, 0.0])
    assert s.counts['held_commands'] == 0
    h.clock.t += 0.0035                                             # no answer to t_2 within 2 periods
    s.poll()
    assert s.counts['held_commands'] >= 1 and 'held' in h.events
    assert np.array_equal(h.steps[-1][1], [2.0, 0.0])              # the older command


def test_realtime_command_timeout_applies_zero_effort_and_recovers():
    h = Harness(lockstep=False, wait_cmd=True, command_timeout=0.5)
    s = h.started()
    s.controller_bound = True
    s.on_command(0, np.array([1.0, 1.0]))
    h.clock.t += 0.6
    assert s.timed_out()
    s.tick()
    assert np.array_equal(h.steps[-1][1], [0.0, 0.0]) and s.no_cmd and h.events.count('zero_effort') == 1
    s.tick()
    assert h.events.count('zero_effort') == 1                       # said once
    s.on_command(s.t_ns, np.array([3.0, 3.0]))
    assert not s.timed_out() and s.no_cmd                            # cleared by the next step
    h.clock.t = s.next_wake
    s.tick()
    assert not s.no_cmd and 'command_resumed' in h.events
    assert np.array_equal(h.steps[-1][1], [3.0, 3.0])


def test_realtime_start_without_any_command_after_the_timeout():
    h = Harness(lockstep=False, wait_cmd=True, command_timeout=0.5)
    s = h.started()
    s.controller_bound = True
    h.clock.t += 0.4
    s.watch()
    assert s.rt_waiting
    h.clock.t += 0.2
    s.watch()
    assert h.events == ['start_without_command'] and s.rt_active and s.no_cmd
    h.clock.t += 0.0011
    s.poll()
    assert s.k == 1 and np.array_equal(h.steps[-1][1], [0.0, 0.0])


def test_pause_step_reset_and_a_new_rate_in_realtime():
    h = Harness(lockstep=False, wait_cmd=False)
    s = h.started()
    s.pause()
    assert s.state == 'paused' and not s.rt_active and h.schedules[-1] is None
    h.clock.t += 1.0
    assert s.poll() == 0.1 and s.k == 0
    assert s.step_once() == 'stepped' and s.k == 1
    s.resume()
    assert s.state == 'running' and s.rt_active and s.next_wake == pytest.approx(h.clock.t + 0.001)
    h.cfg['real_time_factor'] = 0.5
    s.rate_changed()
    assert s.next_wake == pytest.approx(h.clock.t + 0.002)
    s.on_command(0, np.array([7.0, 7.0]))
    s.reset()
    assert s.k == 0 and s.state == 'running' and s.counts['resets'] == 1 and np.array_equal(s.u, [0.0, 0.0])
    s.stop()
    s.reset()
    assert s.state == 'running'                                     # a finished plant runs again after a reset


@pytest.mark.parametrize('rtf', [1.0, 0.25, 4.0])
def test_realtime_never_steps_before_its_due_time_and_never_skips_one(rtf):
    """The schedule's promise (what a real-time factor above 1 would break), on random polls."""
    rng = np.random.default_rng(3)
    h = Harness(lockstep=False, wait_cmd=False, rtf=rtf, step_cost=0.0001)
    s = h.started()
    w0, period = h.clock.t, 1e-3 / rtf
    stamps = []
    h.publish = lambda: stamps.append((s.k, h.clock.t))
    s._publish = h.publish
    while s.k < 500:
        h.clock.t += min(s.poll(), rng.exponential(period))
    ks = [k for k, _ in stamps]
    assert ks == list(range(1, len(ks) + 1))
    for k, t in stamps:
        assert t - 0.0001 >= w0 + k * period - 1e-12           # step k-1 -> k started at or after its due time


def test_the_plant_nodes_windowed_real_time_factor_leaves_paused_time_out(monkeypatch):
    """PlantNode._windowed_rate on a fake clock (arithmetic, not a timing claim): 500 steps of 1 ms
    in a 1 s window of which 0.5 s were paused is a factor 1.0 (the lifetime average with the pause
    was 0.5); a window spent paused gives no figure; 4 significant digits."""
    from types import SimpleNamespace

    from admt_ros.ros import plant_node
    from admt_ros.ros.plant_node import PlantNode
    now = [10.0]
    monkeypatch.setattr(plant_node.time, 'monotonic', lambda: now[0])
    n = SimpleNamespace(counts={'steps': 0}, dt=0.001, state='running', _paused_s=0.0, _paused_at=None,
                        _window=(10.0, 0, 0.0))
    n._paused_total = lambda t: PlantNode._paused_total(n, t)
    now[0], n.counts['steps'] = 10.25, 250              # 0.25 s running
    n._paused_at = 10.25                                # paused for 0.5 s
    now[0] = 10.75
    n._paused_s, n._paused_at = 0.5, None               # resumed
    now[0], n.counts['steps'] = 11.0, 500               # 0.25 s running
    w = PlantNode._windowed_rate(n)
    assert w == {'real_time_factor': 1.0, 'real_time_factor_window_s': 1.0}
    n._paused_at = 11.0                                 # a window spent paused: no figure
    now[0] = 12.0
    assert PlantNode._windowed_rate(n) == {}
    n._paused_s, n._paused_at = 1.5, None
    now[0], n.counts['steps'] = 12.3, 800               # 0.3 s wall for 0.3 s sim, written 4 digits
    assert PlantNode._windowed_rate(n)['real_time_factor'] == 1.0
    now[0], n.counts['steps'] = 12.6, 800 + 1021        # 1.021 s sim in 0.3 s: 3.403
    assert PlantNode._windowed_rate(n)['real_time_factor'] == 3.403


# ---------------------------------------------------------------------------- impersonation evidence
def _genuine_run(rng, watch, events=4000, lag=0.5, p_reset=0.01, p_skip=0.02):
    """A plant publishing states (with resets, some right after another or at t = 0) and a
    controller answering each it receives once, in order, after a random lag; the answers the
    watch flags (none may be: the controller sends them all)."""
    from collections import deque
    k, inflight, flagged = 0, deque([0]), []
    for _ in range(events):
        r = rng.random()
        if r < p_reset:
            watch.reset(k * DT_NS)
            k = 0
            inflight.append(0)
        elif r < lag and inflight:
            t = inflight.popleft()
            if rng.random() >= p_skip:          # a state the controller never got (a full queue): no answer
                flagged += [t] if watch.check(t) else []
        else:
            k += 1
            inflight.append(k * DT_NS)
    while inflight:
        t = inflight.popleft()
        flagged += [t] if watch.check(t) else []
    return flagged


def test_answer_watch_never_flags_the_controller_across_resets():
    """Seeded (2121): 40 runs of 4000 events with resets every ~100 events (in-flight answers
    from before a reset arrive after it, resets back to back and at t = 0): nothing flagged."""
    import random

    from admt_ros.ros.stepping import AnswerWatch
    rng = random.Random(2121)
    for _ in range(40):
        assert _genuine_run(rng, AnswerWatch(), p_reset=rng.choice([0.0, 0.01, 0.05, 0.3])) == []


def test_answer_watch_flags_a_second_answer_or_an_older_stamp():
    from admt_ros.ros.stepping import AnswerWatch
    w = AnswerWatch()
    assert not w.check(0) and not w.check(DT_NS)
    assert w.check(DT_NS)                                   # a second answer to t_1
    assert w.check(0)                                       # older than the newest
    assert not w.check(2 * DT_NS)
    # a reset at t_49 with the answer to it in flight: it, then the new episode's t_0 pass; a
    # second t_0 does not
    w = AnswerWatch()
    for k in range(49):
        assert not w.check(k * DT_NS)
    w.reset(49 * DT_NS)
    assert not w.check(49 * DT_NS) and not w.check(0) and not w.check(DT_NS)
    assert w.check(0)
    # two resets at t = 0: three answers to t_0 pass, a fourth does not
    w = AnswerWatch()
    assert not w.check(0)
    w.reset(0)
    w.reset(0)
    assert not w.check(0) and not w.check(0) and w.check(0)
    # once a stamp passes every earlier episode's states no drop is left for an impersonator
    # (here the controller never got the states t_4..t_9 nor the new episode's first ten)
    w = AnswerWatch()
    for k in range(4):
        w.check(k * DT_NS)
    w.reset(9 * DT_NS)
    assert not w.check(10 * DT_NS) and w.check(10 * DT_NS)


def test_answer_watch_catches_an_impersonator_answering_every_state():
    """Seeded (2121): a second sender answering every state under the same name, its answers
    interleaved at random with the controller's: flagged within the first states."""
    import random

    from admt_ros.ros.stepping import AnswerWatch
    rng = random.Random(2121)
    for _ in range(20):
        w = AnswerWatch()
        answers = []
        for k in range(50):
            pair = [k * DT_NS, k * DT_NS]
            rng.shuffle(pair)
            answers += pair
        first = next(i for i, t in enumerate(answers) if w.check(t))
        assert first == 1                                   # the second answer to t_0


def test_gid_hex_is_the_graphs_spelling():
    from admt_ros.ros.stepping import gid_hex
    assert gid_hex([1, 15, 120, 253] + [0] * 12) == '01.0f.78.fd.' + '.'.join(['00'] * 12)
