"""ros/scheduling.py: SCHED_FIFO asked, refused and given back (fake clock and CPU; the system
call replaced, so no thread of the test process changes its scheduling)."""
import os

import pytest

from admt_ros.ros import scheduling as sch


class Fake:
    def __init__(self):
        self.wall = 0.0
        self.cpu = 0.0
        self.calls = []

    def set_all(self, policy, priority):
        self.calls.append((policy, priority))


@pytest.fixture
def fake(monkeypatch):
    f = Fake()
    monkeypatch.setattr(sch, '_set_all', f.set_all)
    return f


def make(f):
    return sch.Scheduling(clock=lambda: f.wall, cpu=lambda: f.cpu)


def test_zero_asks_for_nothing(fake):
    s = make(fake)
    assert s.request(0) is None
    assert s.state == 'normal' and not s.fifo and fake.calls == []


def test_granted_then_kept_while_the_process_sleeps(fake):
    s = make(fake)
    assert s.request(50) is None
    assert fake.calls == [(os.SCHED_FIFO, 50)] and s.state == 'SCHED_FIFO 50'
    for _ in range(5):                  # 0.6 s of CPU per wall second: a plant keeping real time
        fake.wall += 1.0
        fake.cpu += 0.6
        assert s.check() is None
    assert s.fifo and s.state == 'SCHED_FIFO 50'


def test_a_process_that_keeps_a_core_busy_gives_it_back_once(fake):
    s = make(fake)
    s.request(50)
    fake.wall += 0.5
    fake.cpu += 0.5
    assert s.check() is None            # the window (1 s) is not over
    fake.wall += 0.6
    fake.cpu += 0.6
    why = s.check()
    assert why is not None and '100% of a core' in why
    assert fake.calls[-1] == (os.SCHED_OTHER, 0) and not s.fifo
    assert s.state.startswith('normal (SCHED_FIFO 50 given back at 1.1 s: the process used 100%')
    fake.wall += 2.0
    fake.cpu += 2.0
    assert s.check() is None and len(fake.calls) == 2          # said and done once


def test_refused_is_named(monkeypatch, fake):
    def deny(*a):
        raise PermissionError(1, 'Operation not permitted')
    monkeypatch.setattr(sch, '_set_all', deny)
    s = make(fake)
    why = s.request(50)
    assert why.startswith('not permitted (RLIMIT_RTPRIO')
    assert s.state == f'normal (SCHED_FIFO 50 refused: {why})' and not s.fifo
    assert s.check() is None


def test_every_thread_of_the_process_is_set(monkeypatch):
    seen = []
    monkeypatch.setattr(sch.os, 'sched_setscheduler', lambda tid, pol, par: seen.append((tid, pol, par.sched_priority)))
    sch._set_all(os.SCHED_FIFO, 7)
    assert sorted(t for t, _, _ in seen) == sorted(int(t) for t in os.listdir('/proc/self/task'))
    assert {(p, q) for _, p, q in seen} == {(os.SCHED_FIFO, 7)}


def test_a_realtime_graph_gives_its_controller_the_plants_priority():
    """graph.node_specs (what admt-ros run and the launch file start): in realtime the controller
    gets the plant's thread_priority (the node default, or the scenario's); lockstep asks none."""
    from admt_ros.core import graph, scenario as scn
    from admt_ros.core.node_params import PLANT_NODE_PARAMS

    def specs(mode, **plant):
        s = scn.load('continuum_circle_smbsc').with_overrides(mode=mode)
        s.plant.params.update(plant)
        return {n.role: n.parameters for n in graph.node_specs(s)}
    default = next(p.default for p in PLANT_NODE_PARAMS if p.name == 'thread_priority')
    assert default == 50
    assert specs('realtime')['controller']['thread_priority'] == 50
    rt = specs('realtime', thread_priority=7)
    assert rt['controller']['thread_priority'] == 7 and rt['plant']['thread_priority'] == 7
    assert 'thread_priority' not in specs('lockstep')['controller']
