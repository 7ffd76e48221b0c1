"""Where one step's time goes inside the node processes: prints one JSON object.

The graph of a scenario (default ``continuum_circle_smbsc``, lockstep, two processes, the
harness observing /diagnostics only) runs with every call on a step's path timed inside the
node processes: a ``sitecustomize`` on the nodes' PYTHONPATH (a temporary directory, nothing
in the package) wraps the plant's command callback, its model step (``_advance``), its state
publication, the controller's state callback, its law (``compute``) and reference, the
JointState codec's ``decode`` / ``encode`` / ``stamped`` / ``finite`` and rclpy's ``Publisher.publish``
with ``perf_counter_ns``. Each process writes the durations' median and mean (the first 200
calls, start-up and compilation, left out) when it exits. The same pure calls are then
timed in a loop in this process (``timeit``, best of 7): the ratio of the two is what the
node's surroundings (executor, DDS, the other process) cost the same code: cold caches.

``critical_path_us`` estimates what a lockstep round trip waits for beyond the two
``publish`` calls: the plant's callback up to its ``publish`` (decode, checks, the step with
the state's arrays written into the message template, the state's bytes: ``stamped``) and the controller's callback up to its ``publish`` (decode, law, encode;
the next state's reference is sampled after the ``publish``); the bare ping-pong of
``bench_graph.py`` does a decode and an encode on each side. Each run is paired with a run of that bare ping-pong just before it: with its round
trip T, ``ratio_bound_compiled_work_only`` = T / (T + the model's step and the law inside the
nodes) is the most a lockstep step could reach of the bare rate were the nodes' Python
around the kernels free; 0.8 allows 0.25 T beyond the bare work. The wrappers cost about
1 µs each (``paired_ratio_instrumented`` is below ``bench_graph.py``'s lockstep ratio).

``--time-mode realtime`` runs ``--seconds`` of simulated time in real time with ``--record``
(FIFO, the default scheduling) and reports, for every tick of the plant's loop that stepped
late, why (``late_ticks.by_cause``): the loop away for 0.5 ms or more since the previous tick,
with the wrapped calls (the callbacks, a marker drawing, a bag chunk's end) and garbage
collections of 0.3 ms or more inside that absence, or 'nothing of ours' (another thread
holding the GIL, another process, the VM); or the loop back at once and the steps themselves
running past their due times ('steps longer than the period').

    .venv/bin/python bench/bench_step_path.py [--scenario NAME] [--seconds 2] [--reps 3]
                                              [--time-mode lockstep|realtime]
"""
from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import tempfile
import timeit
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent))

from bench_graph import pingpong  # noqa: E402  (the same bare ping-pong, the same process layout)

SKIP = 200          # the first calls of each wrapped function: start-up, compilation, cache loads

SITE = r'''
import atexit, json, os, sys, time
_out = os.environ.get('ADMT_STEP_PATH_OUT')
_who = os.path.basename(sys.argv[0]) if sys.argv and sys.argv[0] else ''
if _out and ('plant' in _who or 'controller' in _who):
    _acc = {}
    _long = []          # (name, start, duration) [ns, perf_counter = CLOCK_MONOTONIC] of calls over 0.3 ms
    _late = []          # realtime: (tick start, previous tick end, late steps in it, previous tick's duration) [ns]

    def _wrap(cls, name, key=None):
        f = cls.__dict__.get(name)
        if f is None:
            return
        key = key or f'{cls.__name__}.{name}'
        d = _acc.setdefault(key, [])

        def w(*a, **k):
            t = time.perf_counter_ns()
            try:
                return f(*a, **k)
            finally:
                dt = time.perf_counter_ns() - t
                d.append(dt)
                if dt > 300_000 and len(_long) < 100_000:
                    _long.append((key, t, dt))
        setattr(cls, name, w)

    def _gc(phase, info, _t=[0]):
        if phase == 'start':
            _t[0] = time.perf_counter_ns()
        elif len(_long) < 100_000:
            _long.append((f'gc (generation {info["generation"]})', _t[0], time.perf_counter_ns() - _t[0]))

    def _report():
        rows = {}
        for k, v in _acc.items():
            v = v[%(skip)d:]
            if v:
                v.sort()
                rows[k] = {'calls': len(v), 'median_us': v[len(v) // 2] / 1e3, 'mean_us': sum(v) / len(v) / 1e3,
                           'p90_us': v[int(0.9 * (len(v) - 1))] / 1e3}
        with open(os.path.join(_out, f'{_who}.{os.getpid()}.json'), 'w') as fh:
            json.dump({'process': _who, 'calls': rows, 'long': _long, 'late_ticks': _late}, fh)
    atexit.register(_report)

    import rclpy.publisher
    _wrap(rclpy.publisher.Publisher, 'publish')
    import admt_ros.ros.msgs as _m
    for _n in ('decode', 'encode', 'stamped', 'finite'):
        _wrap(_m.JointStateCodec, _n)
    import importlib, inspect
    from admt_ros.core import interfaces as _i
    if 'plant' in _who:
        import admt_ros.ros.plant_node as _p
        import admt_ros.ros.stepping as _s
        for _n in ('_on_command', '_advance', '_publish_state', '_draw_markers'):
            _wrap(_p.PlantNode, _n)
        _wrap(_s.Stepper, 'tick')
        _wrap(_m.OutputFiller, 'fill')
        import admt_ros.bag.tap as _bt
        _wrap(_bt.BagTap, 'put')
        for _mod in ('continuum', 'fourbar', 'prr3', 'train'):
            _mm = importlib.import_module(f'admt_ros.models.{_mod}')
            for _o in list(vars(_mm).values()):
                if inspect.isclass(_o) and issubclass(_o, _i.PlantModel) and _o.__module__ == _mm.__name__:
                    for _n in ('step', 'step_into', 'outputs', 'joint_efforts', 'markers'):
                        _wrap(_o, _n, f'model.{_n}')
        if os.environ.get('ADMT_STEP_PATH_LATE'):
            import gc
            gc.callbacks.append(_gc)
            for _n in ('_watch', '_periodic_diagnostics', '_guard_tick', '_srv_pause', '_srv_step', '_srv_reset'):
                _wrap(_p.PlantNode, _n)
            import admt_ros.bag.writer as _bw
            _wrap(_bw.BagWriter, 'flush')
            _tick = _s.Stepper.tick
            _prev = [0, 0]          # the previous tick's start and end

            def _late_tick(self):
                n0 = self.counts['late_steps']
                t = time.perf_counter_ns()
                try:
                    return _tick(self)
                finally:
                    if self.counts['late_steps'] > n0 and len(_late) < 100_000:
                        _late.append((t, _prev[1], self.counts['late_steps'] - n0, _prev[1] - _prev[0]))
                    _prev[0], _prev[1] = t, time.perf_counter_ns()
            _s.Stepper.tick = _late_tick
    else:
        import admt_ros.ros.controller_node as _c
        _wrap(_c.ControllerNode, '_on_state')
        for _mod in ('smbsc', 'fl', 'fuzzy'):
            _mm = importlib.import_module(f'admt_ros.control.{_mod}')
            for _o in vars(_mm).values():
                if inspect.isclass(_o) and issubclass(_o, _i.ControlLaw) and 'compute' in _o.__dict__:
                    _wrap(_o, 'compute', 'law.compute')
        for _mod in ('continuum', 'fourbar', 'prr3', 'train'):
            _mm = importlib.import_module(f'admt_ros.models.{_mod}')
            for _o in list(vars(_mm).values()):
                if inspect.isclass(_o) and issubclass(_o, _i.Reference) and _o.__module__ == _mm.__name__:
                    _wrap(_o, '__call__', 'reference')
        _wrap(_m.OutputFiller, 'fill')
        _wrap(_m.TrajectoryFiller, 'fill')
'''


def run_graph(scenario: str, seconds: float, out_dir: str, site_dir: str, realtime: bool = False) -> dict:
    """Lockstep: ~``seconds`` of wall time at ~3000 steps/s; realtime: ``seconds`` of simulated
    time with --record (the nodes write their own topics, as ``run --record``)."""
    from admt_ros.core import scenario as scn
    from admt_ros.harness import run_scenario
    s = scn.load(scenario)
    old = {k: os.environ.get(k) for k in ('PYTHONPATH', 'ADMT_STEP_PATH_OUT', 'ADMT_STEP_PATH_LATE')}
    os.environ['PYTHONPATH'] = os.pathsep.join(filter(None, [site_dir, old['PYTHONPATH']]))
    os.environ['ADMT_STEP_PATH_OUT'] = out_dir
    if realtime:
        os.environ['ADMT_STEP_PATH_LATE'] = '1'
    try:
        if realtime:
            with tempfile.TemporaryDirectory(prefix='admt_step_path_bag_') as bag:
                res = run_scenario(s, mode='subprocess', duration=seconds, time_mode='realtime',
                                   record_dir=str(Path(bag, 'bag')), collect='diagnostics')
        else:
            res = run_scenario(s, mode='subprocess', duration=seconds * 3000 * s.dt, collect='diagnostics')
    finally:
        for k, v in old.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v
    procs, plant = {}, {}
    for f in Path(out_dir).glob('*.json'):
        d = json.loads(f.read_text())
        side = 'plant' if 'plant' in d['process'] else 'controller'
        procs[side] = d['calls']
        if side == 'plant':
            plant = d
        f.unlink()
    ps = res.plant_stats
    out = {'steps_per_s': ps.get('steps_per_s'), 'steps': ps.get('steps'), 'nodes': procs}
    if realtime:
        out.update({k: ps.get(k) for k in ('real_time_factor', 'late_steps', 'late_steps_after_grace',
                                            'held_commands', 'max_lateness_s')})
        out['late_ticks'] = attribute(plant.get('late_ticks', []), plant.get('long', []))
    return out


def attribute(late, long, away_ns: int = 500_000) -> dict:
    """Why each late tick of the plant's loop was late. The loop away for ``away_ns`` or more
    between the previous tick's end and this one's start: the wrapped calls and garbage
    collections of 0.3 ms or more inside that absence, or 'loop away: nothing of ours' (another
    thread holding the GIL, another process, the VM). Otherwise the loop came back at once and
    the steps themselves ran past their due times: 'steps longer than the period' (the previous
    tick's own duration is in ``previous_tick_ms``)."""
    causes, gaps, prev = {}, [], []
    for start, prev_end, _n, prev_dur in late:
        if not prev_end:
            continue
        gap = start - prev_end
        if gap >= away_ns:
            hit = sorted({name for name, t, d in long if t < start and t + d > prev_end})
            key = 'loop away: ' + (' + '.join(hit) or 'nothing of ours')
        else:
            key = 'steps longer than the period'
        causes[key] = causes.get(key, 0) + 1
        gaps.append(gap / 1e6)
        prev.append(prev_dur / 1e6)

    def stat(v):
        v = sorted(v)
        return {'median': v[len(v) // 2], 'max': v[-1]} if v else {}
    return {'ticks': len(late), 'late_steps': sum(n for _s, _p, n, _d in late), 'by_cause': causes,
            'loop_absence_ms': stat(gaps), 'previous_tick_ms': stat(prev), 'long_calls': _count(long)}


def _count(long) -> dict:
    out = {}
    for name, _t, d in long:
        c = out.setdefault(name, {'calls': 0, 'max_ms': 0.0})
        c['calls'] += 1
        c['max_ms'] = max(c['max_ms'], d / 1e6)
    return out


def warm(scenario: str) -> dict:
    """The same pure calls in a loop in this process (µs per call, best of 7)."""
    import numpy as np

    from admt_ros.core import scenario as scn
    from admt_ros.ros.msgs import JointStateCodec
    s = scn.load(scenario)
    p, c, r = scn.build(s)
    x = np.array(p.initial_state(), float)
    q, qd = p.measure(x)
    u = np.asarray(c.compute(0.0, q, qd, r(0.0)), float)
    names = list(p.joint_names)
    eff = p.joint_efforts(0.0, x, u)
    js = JointStateCodec(names, '', (len(q), len(qd), len(eff)))
    data = bytes(js.encode(1_000_000, q, qd, eff))
    views = js.views
    p.step_into(0.0, x.copy(), u, s.dt, s.dt, *views)
    ref = r(s.dt)
    calls = {
        'model.step_into': lambda: p.step_into(0.0, x, u, s.dt, s.dt, *views),
        'law.compute': lambda: c.compute(s.dt, q, qd, ref),
        'reference': lambda: r(s.dt),
        'JointStateCodec.decode': lambda: js.decode(data),
        'JointStateCodec.encode': lambda: js.encode(1_000_000, q, qd, eff),
        'JointStateCodec.stamped': lambda: js.stamped(1_000_000),
        'JointStateCodec.finite': js.finite,
    }
    out = {}
    for k, f in calls.items():
        n = 2000
        out[k] = min(timeit.repeat(f, number=n, repeat=7)) / n * 1e6
    return out


def critical_path(nodes: dict) -> dict:
    """µs a lockstep round trip waits for beyond the two publish calls (medians; see the module text)."""
    pl, co = nodes.get('plant', {}), nodes.get('controller', {})

    def med(d, k):
        return d.get(k, {}).get('median_us', 0.0)
    # the plant's callback: everything but the state's publish and what follows it (outputs,
    # markers, /clock: not subscribed in this run)
    # (the state's message: the step wrote its arrays into the template, ``stamped`` makes the bytes)
    state_enc = med(pl, 'JointStateCodec.stamped')
    plant = med(pl, 'PlantNode._on_command') - med(pl, 'PlantNode._publish_state') + \
        state_enc + med(pl, 'JointStateCodec.finite')
    # the controller's: everything but its publish and the next state's reference, sampled after
    # the publish (a lockstep state always comes at the time it was sampled for)
    ctrl = med(co, 'ControllerNode._on_state') - med(co, 'Publisher.publish') - med(co, 'reference')
    pong = med(co, 'JointStateCodec.decode') + med(co, 'JointStateCodec.encode')
    return {'plant_us': plant, 'controller_us': ctrl, 'bare_pong_equivalent_us': pong,
            'beyond_bare_us': plant + ctrl - pong - state_enc,
            'compiled_work_us': med(pl, 'PlantNode._advance') + med(co, 'law.compute')}


def main_realtime(a) -> int:
    runs = []
    with tempfile.TemporaryDirectory(prefix='admt_step_path_') as tmp:
        site, out = Path(tmp, 'site'), Path(tmp, 'out')
        site.mkdir()
        out.mkdir()
        (site / 'sitecustomize.py').write_text(SITE % {'skip': SKIP})
        for _ in range(a.reps):
            runs.append(run_graph(a.scenario, a.seconds, str(out), str(site), realtime=True))
    print(json.dumps({'benchmark': 'step_path', 'time_mode': 'realtime', 'scenario': a.scenario,
                      'cores': os.cpu_count(), 'load_1min': os.getloadavg()[0], 'runs': runs}, indent=1))
    return 0


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    ap.add_argument('--scenario', default='continuum_circle_smbsc')
    ap.add_argument('--seconds', type=float, default=2.0, help='steady-state seconds per run (at ~3000 steps/s)')
    ap.add_argument('--reps', type=int, default=3)
    ap.add_argument('--time-mode', choices=('lockstep', 'realtime'), default='lockstep',
                    help='realtime: --seconds of simulated time with --record, and what the late ticks waited for')
    a = ap.parse_args()
    if a.time_mode == 'realtime':
        return main_realtime(a)
    os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    runs = []
    with tempfile.TemporaryDirectory(prefix='admt_step_path_') as tmp:
        site = Path(tmp, 'site')
        site.mkdir()
        (site / 'sitecustomize.py').write_text(SITE % {'skip': SKIP})
        out = Path(tmp, 'out')
        out.mkdir()
        for _ in range(a.reps):              # interleaved with the bare ping-pong of bench_graph.py
            bare = pingpong(a.seconds)['round_trips_per_s']
            g = run_graph(a.scenario, a.seconds, str(out), str(site))
            cp = g['critical_path_us'] = critical_path(g['nodes'])
            rt = 1e6 / bare                   # the bare round trip [µs]
            g['bare_round_trips_per_s'] = bare
            g['paired_ratio_instrumented'] = (g['steps_per_s'] or 0.0) / bare
            # the most a lockstep step can reach of the bare round trip if the nodes did nothing
            # but the bare ping-pong's work and the compiled model and law (no Python around them)
            g['ratio_bound_compiled_work_only'] = rt / (rt + cp['compiled_work_us'])
            g['ratio_bound_at_0_8_allows_beyond_bare_us'] = 0.25 * rt
            runs.append(g)
    w = warm(a.scenario)
    best = min(runs, key=lambda g: g['critical_path_us']['plant_us'] + g['critical_path_us']['controller_us'])
    inside = {**{f'plant:{k}': v['median_us'] for k, v in best['nodes'].get('plant', {}).items()},
              **{f'controller:{k}': v['median_us'] for k, v in best['nodes'].get('controller', {}).items()}}
    # the same call inside the node against the warm loop (the model's step inside: _advance, with
    # its few lines of Python around the kernel)
    pairs = {'model.step_into': 'plant:PlantNode._advance', 'law.compute': 'controller:law.compute',
             'JointStateCodec.decode': 'plant:JointStateCodec.decode',
             'JointStateCodec.stamped': 'plant:JointStateCodec.stamped',   # the state's bytes (after step_into)
             'JointStateCodec.finite': 'plant:JointStateCodec.finite'}
    cold = {k: inside[v] / w[k] for k, v in pairs.items() if v in inside and w.get(k)}
    print(json.dumps({'benchmark': 'step_path', 'scenario': a.scenario, 'cores': os.cpu_count(),
                      'load_1min': os.getloadavg()[0], 'runs': runs,
                      'median_critical_path_us': {k: statistics.median(r['critical_path_us'][k] for r in runs)
                                                  for k in runs[0]['critical_path_us']},
                      'median_ratio_bound_compiled_work_only': statistics.median(
                          r['ratio_bound_compiled_work_only'] for r in runs),
                      'warm_loop_us': w, 'inside_over_warm': cold}, indent=1))
    return 0


if __name__ == '__main__':
    sys.exit(main())
