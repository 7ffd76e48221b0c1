"""The live graph's figures (issue 13): prints one JSON object.

* ``lockstep``: the continuum plant and its SMBSC controller as two processes (the harness
  observing /diagnostics only), the plant's own steps/s from its first to its last step,
  against a raw-bytes message ping-pong between two processes with the same two messages
  (a JointState of 8 joints out, an 8-effort JointState back), counted the same way (from
  the first answer, no warm-up dropped on either side). The runs are interleaved
  (``--lockstep-reps``, default 5) and paired: the ratio of each lockstep run to the ping-pong
  run next to it, and their median (goal >= 0.8); the same for the CPU time per step of one
  side (the plant process, the ping peer); and a third interleaved run, the ping peer doing
  the continuum plant's per-step work itself (``ping_model``), which separates what the
  model costs from what the node costs; and a fourth, both peers doing their node's per-step
  work (``ping_model`` against ``pong_law``: the SMBSC law, and the reference sampled after
  the answer for the next state, as the controller node does), the ceiling of the lockstep
  ratio for nodes with no machinery around the work (``median_paired_work_ratio``).
* ``startup``: the parts of a two-node ``admt-ros run`` start-up, each best of N: interpreter
  and imports of each node, the first call of the compiled kernels (numba cache load),
  discovery (a fresh node matching a running one), and the whole: ``admt-ros run
  continuum_circle_smbsc --json`` run as a process, its ``startup_s`` (the process's start
  to the plant's first step, what ``run --json`` reports) and ``harness_startup_s`` (from the
  harness call).
* ``publish_cost``: the wall time of one raw-bytes ``publish`` of an 8-effort JointState
  (our QoS: reliable, keep last 1000) at 1 kHz with 0, 1 and 2 subscribers in other
  processes (median, 90th percentile, mean; interleaved, each config ``--reps`` times, best
  median). Every message a step sends costs its publisher this much.
* ``platform``: what this machine does to a trivial 1 kHz loop without ROS, in the same run:
  a busy loop's gaps (the process not running: hypervisor steal, preemption) and a
  sleep-paced loop's late steps (started more than one period late), with the steal time
  from /proc/stat. A plant cannot be on time more often than this floor.
* ``realtime``: every shipped scenario with ``--time-mode realtime`` and ``--record``: the
  plant's measured real-time factor (first to last step), late steps (all, and after the
  first 0.2 s of sim time), the worst lateness, the held commands (steps that applied a
  command older than the answer to the previous state), whether the bag holds every
  reported message, and the graph's CPU per simulated second in the steady state (every node
  process's CPU time from /proc, sampled 0.3 s after the plant's first step, found by its
  start-up timeline mark, and 0.3 s before the end, over the wall time between, over the
  real-time factor; per process in ``graph_cpu_per_sim_s_by_process``; goal <= 1.0). The
  earlier figure, ``graph_cpu_per_sim_s_by_difference`` (getrusage of the run less that of a
  0.1 s run of the same graph), carries the start-up's ~2 s of CPU and its spread.

    .venv/bin/python bench/bench_graph.py [--reps 3] [--lockstep-reps 5] [--seconds 3]
                                          [--realtime-duration 2] [--scenarios a,b] [--command-wait W]
                                          [--skip-lockstep] [--skip-startup] [--skip-publish-cost]
                                          [--skip-realtime]

The machine load (1-minute load average, from /proc/loadavg) is reported before and after.
"""
from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent))

NAMES = [f's{i}' for i in range(1, 5)] + [f'theta{i}' for i in range(1, 5)]


def _load():
    with open('/proc/loadavg') as f:
        return float(f.read().split()[0])


# ----------------------------------------------------------------------------- ping-pong
def _peer(role: str, seconds: float):
    """One side of the ping-pong (a child process): 'ping' starts and counts, 'pong' answers;
    'ping_model' is 'ping' doing the continuum plant's per-step work on each answer (the step
    writing the state's arrays into the message template, its bytes, the finiteness checks)
    without the node around it."""
    import numpy as np
    import rclpy
    from rclpy.experimental import EventsExecutor
    from sensor_msgs.msg import JointState

    from admt_ros.ros.msgs import QOS, JointStateCodec
    rclpy.init()
    node = rclpy.create_node(f'bench_{role}')
    state = JointStateCodec(NAMES, '', (8, 8, 8))
    cmd = JointStateCodec(NAMES, '/bench_pong', (0, 0, 8))
    z = np.zeros(8)
    ex = EventsExecutor()
    ex.add_node(node)
    if role in ('pong', 'pong_law'):
        pub = node.create_publisher(JointState, '/bench/effort_command', QOS)

        def answer(data):
            r = state.decode(data)
            pub.publish(cmd.encode(r[0], (), (), r[1] + 1.0))
        if role == 'pong_law':
            import gc

            from admt_ros.core import scenario as scn
            from admt_ros.ros.msgs import finite_vector
            _, law, ref = scn.build(scn.load('continuum_circle_smbsc'))
            law.compute(0.0, z, z, ref(0.0))             # compiled kernels loaded before timing
            gc.collect()
            gc.freeze()

            ahead = [None, None, None]                   # t_ns sampled ahead, its sample, the last t_ns

            def answer(data):                            # the controller's per-state work, no node
                r = state.decode(data)
                t_ns = r[0]
                t = t_ns * 1e-9
                rs = ahead[1] if ahead[0] == t_ns else ref(t)
                u = np.asarray(law.compute(t, r[1].copy(), r[2].copy(), rs), float)
                if not finite_vector(u):
                    u = np.zeros(8)
                pub.publish(cmd.encode(t_ns, (), (), u))
                if ahead[2] is not None and t_ns > ahead[2]:  # as the node does: the last two states' spacing
                    nxt = 2 * t_ns - ahead[2]
                    ahead[0], ahead[1] = nxt, ref(nxt * 1e-9)
                ahead[2] = t_ns
        node.create_subscription(JointState, '/bench/joint_states', answer, QOS, raw=True)
        end = time.monotonic() + seconds + 30
        while time.monotonic() < end:
            ex.spin_once(timeout_sec=0.1)
        return
    pub = node.create_publisher(JointState, '/bench/joint_states', QOS)
    n = {'k': 0, 't0': None, 't1': None, 'k0': 0}
    warm = 0.0        # from the first answer, as the plant counts from its first step (paired runs)
    if role == 'ping_model':
        import gc

        from admt_ros.models.continuum import ContinuumArm
        from admt_ros.ros.msgs import finite_vector
        m = ContinuumArm()
        xs = [np.array(m.initial_state(), float)]
        m.step_into(0.0, xs[0].copy(), z, 1e-3, 1e-3, *state.views)   # compiled kernels loaded before timing
        gc.collect()
        gc.freeze()                                      # as run_node does

        views = state.views

        def answer(r):                                   # as the plant node: step_into its template
            u = r[3]
            if not finite_vector(u):
                return
            u = u.copy()
            k = n['k']
            xs[0] = m.step_into(k * 1e-3, xs[0], u, 1e-3, (k + 1) * 1e-3, *views)
            data = state.stamped(r[0] + 1)
            state.finite()
            pub.publish(data)
    else:
        def answer(r):
            pub.publish(state.encode(r[0] + 1, r[3], z, z))

    def on_cmd(data):
        r = cmd.decode(data)
        n['k'] += 1
        now = time.monotonic()
        if n['t0'] is None and now - n['start'] >= warm:
            n['t0'], n['k0'], n['c0'] = now, n['k'], time.process_time()
        if n['t0'] is not None and now - n['t0'] >= seconds:
            n['t1'], n['c1'] = now, time.process_time()
            return
        answer(r)
    node.create_subscription(JointState, '/bench/effort_command', on_cmd, QOS, raw=True)
    while pub.get_subscription_count() < 1 or node.count_publishers('/bench/effort_command') < 1:
        ex.spin_once(timeout_sec=0.05)
    time.sleep(0.3)
    n['start'] = time.monotonic()
    pub.publish(state.encode(0, z, z, z))
    while n['t1'] is None:
        ex.spin_once(timeout_sec=1.0)
    k = n['k'] - n['k0']
    print(json.dumps({'round_trips_per_s': k / (n['t1'] - n['t0']), 'cpu_per_round_trip_s': (n['c1'] - n['c0']) / k}),
          flush=True)


def pingpong(seconds: float, ping: str = 'ping', pong: str = 'pong') -> dict:
    from admt_ros.harness import ros_domain
    with ros_domain() as dom:
        env = dict(os.environ, ROS_DOMAIN_ID=str(dom))
        me = [sys.executable, str(Path(__file__).resolve())]
        pong = subprocess.Popen(me + ['--peer', pong, '--seconds', str(seconds)], env=env)
        try:
            out = subprocess.run(me + ['--peer', ping, '--seconds', str(seconds)], env=env, capture_output=True,
                                 text=True, timeout=120)
        finally:
            pong.kill()
            pong.wait()
    return json.loads(out.stdout.strip().splitlines()[-1])


def lockstep(seconds: float, dt: float) -> dict:
    """Plant + SMBSC controller, two processes; the plant's own figures."""
    from admt_ros.core import scenario as scn
    from admt_ros.harness import run_scenario
    s = scn.load('continuum_circle_smbsc')
    dt = dt or s.dt
    res = run_scenario(s, mode='subprocess', duration=seconds * 3000 * dt, dt=dt, collect='diagnostics')
    ps = res.plant_stats
    return {'steps_per_s': ps.get('steps_per_s'), 'steps': ps.get('steps'), 'startup_s': res.startup_s,
            'cpu_per_step_s': ps.get('cpu_per_step_s')}


# ----------------------------------------------------------------------------- start-up
def _time_cmd(code: str) -> float:
    t = time.perf_counter()
    subprocess.run([sys.executable, '-c', code], check=True, capture_output=True)
    return time.perf_counter() - t


def bytecode_state() -> dict:
    """Whether the node processes measured load the package's compiled bytecode: with
    PYTHONDONTWRITEBYTECODE set and no __pycache__ written, every node compiles the modules it
    imports at each start (0.1-0.25 s more to the first step here, A/B of 2026-12-24)."""
    import importlib.util
    mods = ('admt_ros.ros.plant_node', 'admt_ros.ros.controller_node', 'admt_ros.harness', 'admt_ros.models.continuum')
    stale = []
    for m in mods:
        src = importlib.util.find_spec(m).origin
        pyc = importlib.util.cache_from_source(src)
        if not (os.path.exists(pyc) and os.path.getmtime(pyc) >= os.path.getmtime(src)):
            stale.append(m)
    return {'dont_write_bytecode': bool(os.environ.get('PYTHONDONTWRITEBYTECODE')),
            'modules_without_current_pyc': stale}


def startup(reps: int, gates=('on',)) -> dict:
    parts = {
        'python_bare_s': 'pass',
        'import_rclpy_s': 'import rclpy',
        'import_plant_node_s': 'import admt_ros.ros.plant_node, admt_ros.models.continuum',
        'import_controller_node_s': 'import admt_ros.ros.controller_node, admt_ros.control.smbsc, admt_ros.models.continuum',
        'plant_model_first_step_s': (
            'import time, numpy as np; from admt_ros.models.continuum import ContinuumArm; t = time.perf_counter(); '
            'm = ContinuumArm(); x = m.initial_state(); m.step(0.0, x, np.zeros(8), 1e-3); '
            'print(time.perf_counter() - t)'),
        'controller_law_first_call_s': (
            'import time; from admt_ros.core import scenario as scn; s = scn.load("continuum_circle_smbsc"); '
            'p, c, r = scn.build(s); x = p.initial_state(); q, qd = p.measure(x); t = time.perf_counter(); '
            'c.compute(0.0, q, qd, r(0.0)); print(time.perf_counter() - t)'),
    }
    # the node processes block numba's import of coverage (ros/entry.skip_coverage_import): so do these
    skip = 'from admt_ros.ros.entry import skip_coverage_import; skip_coverage_import(); '
    parts = {k: (v if k in ('python_bare_s', 'import_rclpy_s') else skip + v) for k, v in parts.items()}
    out = {}
    for _ in range(reps):
        for key, code in parts.items():
            if key.endswith('first_step_s') or key.endswith('first_call_s'):
                p = subprocess.run([sys.executable, '-c', code], check=True, capture_output=True, text=True)
                v = float(p.stdout.strip().splitlines()[-1])
            else:
                v = _time_cmd(code)
            out[key] = min(out.get(key, 1e9), v)
        d = discovery()
        out['discovery_init_to_match_s'] = min(out.get('discovery_init_to_match_s', 1e9), d)
        out.setdefault('discovery_init_to_match_s_runs', []).append(d)
        for gate in gates:                          # interleaved
            su = cli_startup(gate)
            tag = '' if gate == 'on' else '_start_gate_off'
            for key in ('startup_s', 'harness_startup_s'):
                k2 = ('run_two_nodes_to_first_step_s' if key == 'startup_s' else 'harness_start_to_first_step_s') + tag
                out[k2] = min(out.get(k2, 1e9), su[key])
                out.setdefault(k2 + '_runs', []).append(su[key])
            out.setdefault('timeline' + tag + '_runs', []).append(su['timeline'])
    for k in [k for k in out if k.endswith('_runs') and not k.startswith('timeline')]:
        out[k[:-5] + '_median'] = statistics.median(out[k])
    for tag in ('', '_start_gate_off'):
        runs = out.get('timeline' + tag + '_runs')
        if runs:
            out['timeline' + tag + '_median_s'] = {k: round(statistics.median(r[k] for r in runs if k in r), 3)
                                                   for k in runs[0]}
    out['goal_run_to_first_step_s'] = 1.5
    out['bytecode'] = bc = bytecode_state()
    if bc['modules_without_current_pyc']:
        print(f"bench_graph: start-up measured without current bytecode for {', '.join(bc['modules_without_current_pyc'])}"
              f"{' (PYTHONDONTWRITEBYTECODE is set)' if bc['dont_write_bytecode'] else ''}: each node compiled them "
              'at its start (python -m compileall admt_ros first)', file=sys.stderr)
    out['startup_definition'] = ('run_two_nodes_to_first_step_s: `admt-ros run continuum_circle_smbsc --json` as a '
                                 "process, its start to the plant's first step: the `startup_s` of run --json")
    return out


def cli_startup(gate: str = 'on') -> dict:
    """`admt-ros run continuum_circle_smbsc --duration 0.01 --json`: its startup_s and harness_startup_s
    (the command picks a free domain itself); ``gate`` 'off': without the start gate
    (ADMT_ROS_NO_START_GATE=1: the domain check first, then the nodes start)."""
    env = {k: v for k, v in os.environ.items() if k != 'ROS_DOMAIN_ID'}
    if gate == 'off':
        env['ADMT_ROS_NO_START_GATE'] = '1'
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / 'run.json'
        cmd = [sys.executable, '-c', 'import sys; from admt_ros.cli import main; sys.exit(main())', 'run',
               'continuum_circle_smbsc', '--duration', '0.01', '--json', str(out)]
        tl = Path(tmp) / 'timeline.txt'
        env['ADMT_ROS_TIMELINE'] = str(tl)
        t0 = time.monotonic()
        p = subprocess.run(cmd, capture_output=True, text=True, timeout=300, env=env)
        if p.returncode != 0:
            raise RuntimeError(f'admt-ros run exited {p.returncode}: {p.stderr.strip().splitlines()[-1:]}')
        d = json.loads(out.read_text())
        marks = _timeline(tl, t0)
    return {'startup_s': d['startup_s'], 'harness_startup_s': d['harness_startup_s'], 'timeline': marks}


def _timeline(path, t0) -> dict:
    """The run's start-up marks (admt_ros/core/timeline.py) as seconds from the bench's launch of
    the CLI process: each label's last mark over the processes (the later node of two)."""
    from admt_ros.core import timeline
    out = {}
    for t, _pid, label in timeline.read(path):
        out[label] = round(t - t0, 4)
    return out


def discovery() -> float:
    """A fresh process's publisher matching a subscriber that already runs: wall seconds from its
    rclpy.init to the match (our Fast DDS profile, as the nodes use it)."""
    from admt_ros.harness import ros_domain
    code_sub = ('import rclpy, time; from std_msgs.msg import String; rclpy.init(); n = rclpy.create_node("d_sub"); '
                'n.create_subscription(String, "/d", lambda m: None, 10); print("up", flush=True); time.sleep(30)')
    # from rclpy.init (the participant) to the match: the match itself mostly lands while the node
    # is being created (timed from the publisher's creation alone it read 7 us)
    code_pub = ('import rclpy, time; from std_msgs.msg import String; t = time.monotonic(); rclpy.init(); '
                'n = rclpy.create_node("d_pub"); p = n.create_publisher(String, "/d", 10)\n'
                'while p.get_subscription_count() < 1: time.sleep(0.002)\n'
                'print(time.monotonic() - t)')
    from admt_ros.core import scenario as scn
    with ros_domain() as dom:
        env = dict(os.environ, ROS_DOMAIN_ID=str(dom), **scn.dds_profile_env())
        sub = subprocess.Popen([sys.executable, '-c', code_sub], env=env, stdout=subprocess.PIPE, text=True)
        try:
            sub.stdout.readline()
            time.sleep(1.0)
            p = subprocess.run([sys.executable, '-c', code_pub], env=env, capture_output=True, text=True, timeout=60)
        finally:
            sub.kill()
            sub.wait()
    return float(p.stdout.strip().splitlines()[-1])


# ----------------------------------------------------------------------------- publish cost
def _cost_peer(role: str, seconds: float, subs: int):
    """'cost_sub': subscribes /bench/cost (reliable, raw); 'cost_pub': publishes at 1 kHz and times each
    publish."""
    import numpy as np
    import rclpy
    from rclpy.experimental import EventsExecutor
    from sensor_msgs.msg import JointState

    from admt_ros.ros.msgs import QOS, JointStateCodec
    rclpy.init()
    node = rclpy.create_node(f'bench_{role}_{os.getpid()}')
    ex = EventsExecutor()
    ex.add_node(node)
    if role == 'cost_sub':
        node.create_subscription(JointState, '/bench/cost', lambda data: None, QOS, raw=True)
        end = time.monotonic() + seconds + 30
        while time.monotonic() < end:
            ex.spin_once(timeout_sec=0.1)
        return
    pub = node.create_publisher(JointState, '/bench/cost', QOS)
    codec = JointStateCodec(NAMES, '/bench', (0, 0, 8))
    while pub.get_subscription_count() < subs:
        ex.spin_once(timeout_sec=0.05)
    time.sleep(0.3)
    z, ts = np.zeros(8), []
    n = int(seconds * 1000)
    t0 = time.monotonic()
    for k in range(n):
        due = t0 + k * 1e-3
        while (now := time.monotonic()) < due:
            ex.spin_once(timeout_sec=due - now)
        data = codec.encode(k, (), (), z)
        a = time.perf_counter()
        pub.publish(data)
        ts.append(time.perf_counter() - a)
    us = np.array(ts[n // 10:]) * 1e6
    print(json.dumps({'median_us': float(np.median(us)), 'p90_us': float(np.percentile(us, 90)),
                      'mean_us': float(us.mean())}), flush=True)


def publish_cost(seconds: float, reps: int) -> dict:
    from admt_ros.harness import ros_domain
    me = [sys.executable, str(Path(__file__).resolve())]
    runs = {n: [] for n in (0, 1, 2)}
    for _ in range(reps):
        for nsub in runs:                             # interleaved
            with ros_domain() as dom:
                env = dict(os.environ, ROS_DOMAIN_ID=str(dom))
                subs = [subprocess.Popen(me + ['--peer', 'cost_sub', '--seconds', str(seconds)], env=env)
                        for _ in range(nsub)]
                try:
                    out = subprocess.run(me + ['--peer', 'cost_pub', '--seconds', str(seconds), '--subs', str(nsub)],
                                         env=env, capture_output=True, text=True, timeout=120)
                finally:
                    for p in subs:
                        p.kill()
                        p.wait()
            runs[nsub].append(json.loads(out.stdout.strip().splitlines()[-1]))
    return {f'{n}_subscribers': min(r, key=lambda x: x['median_us']) for n, r in runs.items()}


# ----------------------------------------------------------------------------- platform floor
def _steal_s() -> float:
    with open('/proc/stat') as f:
        return int(f.readline().split()[8]) / os.sysconf('SC_CLK_TCK')


def platform(seconds: float, period: float = 1e-3) -> dict:
    """A busy loop's gaps and a sleep-paced loop's late steps over ``seconds`` each (no ROS);
    the paced loop also at SCHED_FIFO 50 where allowed (what the real-time nodes ask for)."""
    out = _platform(seconds, period)
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(50))
    except (PermissionError, AttributeError):
        out['paced_fifo'] = 'SCHED_FIFO refused'
        return out
    try:
        f = _platform(seconds, period, busy=False)
    finally:
        os.sched_setscheduler(0, os.SCHED_OTHER, os.sched_param(0))
    out['paced_fifo_late_steps_per_s'] = f['paced_late_steps_per_s']
    out['paced_fifo_max_lateness_s'] = f['paced_max_lateness_s']
    return out


def _platform(seconds: float, period: float = 1e-3, busy: bool = True) -> dict:
    st0 = _steal_s()
    t = time.monotonic()
    end = t + (seconds if busy else 0.0)
    gaps = []
    while t < end:
        n = time.monotonic()
        if n - t > 0.5 * period:
            gaps.append(n - t)
        t = n
    st1 = _steal_s()
    t0 = time.monotonic()
    late, worst, k = 0, 0.0, 0
    while True:
        k += 1
        due = t0 + k * period
        now = time.monotonic()
        if now - t0 > seconds:
            break
        if due - now > 1e-4:
            time.sleep(due - now - 5e-5)
        while (now := time.monotonic()) < due:
            pass
        worst = max(worst, now - due)
        late += now - due > period
    return {'seconds': seconds, 'busy_gaps_over_1_period_per_s': sum(g > period for g in gaps) / seconds,
            'busy_max_gap_s': max(gaps, default=0.0), 'steal_s_during_busy': st1 - st0,
            'paced_late_steps_per_s': late / seconds, 'paced_max_lateness_s': worst}


# ----------------------------------------------------------------------------- realtime
def _children_cpu_s() -> float:
    import resource
    r = resource.getrusage(resource.RUSAGE_CHILDREN)
    return r.ru_utime + r.ru_stime


def _children_cpu() -> dict:
    """pid -> (command name, CPU seconds: user + system, all threads) of this process's children
    (the graph's nodes the harness spawned), from /proc."""
    me, out = os.getpid(), {}
    tick = os.sysconf('SC_CLK_TCK')
    for d in os.listdir('/proc'):
        if not d.isdigit():
            continue
        try:
            with open(f'/proc/{d}/stat') as f:
                st = f.read()
        except OSError:
            continue
        comm, rest = st[st.index('(') + 1:st.rindex(')')], st[st.rindex(')') + 2:].split()
        if int(rest[1]) == me:              # field 4, ppid
            out[int(d)] = (comm, (int(rest[11]) + int(rest[12])) / tick)
    return out


def _run_record(s, duration, command_wait, record_with='nodes', steady=False, priority=None):
    """One realtime --record run of scenario s; (result, CPU seconds of the graph's processes,
    and with ``steady`` the graph's CPU per second of wall time in the steady state: every
    node process's CPU (/proc) sampled 0.3 s after the plant's first step (its start-up
    timeline mark) and 0.3 s before its last one, so start-up is not in it)."""
    import threading

    from admt_ros.core import timeline
    from admt_ros.harness import run_scenario
    with tempfile.TemporaryDirectory() as tmp:
        tl = Path(tmp) / 'timeline.txt'
        old = os.environ.get(timeline.ENV)
        os.environ[timeline.ENV] = str(tl)
        c0 = _children_cpu_s()
        box = {}

        pp = {} if command_wait is None else {'command_wait': command_wait}
        cp = None
        if priority is not None:                    # both nodes (what graph.build gives a controller)
            pp['thread_priority'] = priority
            cp = {'thread_priority': priority} if s.controller is not None else None

        def go():
            try:
                box['res'] = run_scenario(s, mode='subprocess', duration=duration, time_mode='realtime',
                                          record_dir=Path(tmp) / 'bag', record_with=record_with,
                                          plant_params=pp or None, controller_params=cp)
            except Exception as exc:        # noqa: BLE001 - re-raised below
                box['err'] = exc
        th = threading.Thread(target=go)
        th.start()
        rate = None
        try:
            if steady and duration > 1.0:
                while th.is_alive() and not (tl.exists() and 'plant: first step' in tl.read_text()):
                    time.sleep(0.01)
                time.sleep(0.3)
                a, ta = _children_cpu(), time.monotonic()
                time.sleep(max(0.0, duration / s.real_time_factor - 0.6))
                b, tb = _children_cpu(), time.monotonic()
                if th.is_alive():
                    rate = {'cpu_per_wall_s': sum(b[p][1] - a[p][1] for p in b if p in a) / (tb - ta),
                            'per_process': {b[p][0]: round((b[p][1] - a[p][1]) / (tb - ta), 3) for p in b if p in a}}
        finally:
            th.join()
            if old is None:
                os.environ.pop(timeline.ENV, None)
            else:
                os.environ[timeline.ENV] = old
        if 'err' in box:
            raise box['err']
        return box['res'], _children_cpu_s() - c0, rate


def realtime(duration: float, names=None, command_wait=None, short=0.1, variants=('nodes',),
             floor=None, priorities=(None,)) -> dict:
    """Every scenario (or ``names``) in realtime with --record, and the graph's CPU per simulated
    second: the CPU time of the graph's processes (plant, controller, recorder: the bench's
    children, from getrusage) of the ``duration`` run less that of a ``short`` run of the same
    graph (the lesser of one right before and one right after it: start-up and shutdown cancel),
    over the simulated time between them. ``variants``: the ``record_with`` ways, run one after
    the other for each scenario (interleaved); with more than one, each scenario's entry holds
    one result per variant. ``floor``: the platform's paced late steps per second, measured in
    the same run: the goal allows late steps after the grace up to twice it. ``priorities``: the
    plant's ``thread_priority`` values (None: the node's default), interleaved like the variants;
    with more than one, the entries are keyed ``<variant> thread_priority <p>``."""
    from admt_ros.core import scenario as scn
    out = {}
    ways = [(v, p) for v in variants for p in priorities]
    for name in names or scn.list_scenarios():
        s = scn.load(name)
        per = {(v if len(priorities) == 1 else f'{v} thread_priority {p}'):
               _realtime_one(s, duration, command_wait, short, v, floor, p) for v, p in ways}
        out[name] = next(iter(per.values())) if len(ways) == 1 else per
    return out


def _realtime_one(s, duration, command_wait, short, record_with, floor, priority=None):
    load0 = _load()
    d = min(duration, s.duration)
    try:
        # short runs before and after: the lesser (a first run may compile kernels into the cache)
        rs, cpu_short, _ = _run_record(s, min(short, d / 2), command_wait, record_with, priority=priority)
        res, cpu, steady = _run_record(s, d, command_wait, record_with, steady=True, priority=priority)
        rs2, cpu_short2, _ = _run_record(s, min(short, d / 2), command_wait, record_with, priority=priority)
    except Exception as exc:          # noqa: BLE001 - reported, the bench goes on
        return {'error': str(exc).splitlines()[0]}
    if cpu_short2 < cpu_short:
        rs, cpu_short = rs2, cpu_short2
    ps = res.plant_stats
    sim = float(res.signals.t[-1]) if len(res.signals) else 0.0
    sim_short = float(rs.signals.t[-1]) if len(rs.signals) else 0.0
    cpu_per_sim = (cpu - cpu_short) / (sim - sim_short) if sim > sim_short else None
    rtf = ps.get('real_time_factor')
    # the steady state's (start-up excluded; rtf ~1, so per wall s = per simulated s)
    cpu_steady = steady['cpu_per_wall_s'] / rtf if steady and rtf else None
    late_g = ps.get('late_steps_after_grace')
    late_per_s = late_g / max(sim - 0.2, 1e-9) if late_g is not None and sim > 0.2 else None
    late_ok = (late_per_s is not None and floor is not None and late_per_s <= 2.0 * max(floor, 1.0))
    return {'record_with': record_with, 'dt': s.dt, 'real_time_factor': ps.get('real_time_factor'),
                 'scheduling': {'plant': ps.get('scheduling'), 'controller': res.controller_stats.get('scheduling')},
                 'late_steps_after_grace_per_s': late_per_s,
                 'goal_late_within_twice_the_floor': late_ok,
                 'late_steps': ps.get('late_steps'), 'late_steps_after_0.2s': ps.get('late_steps_after_grace'),
                 'max_lateness_s': ps.get('max_lateness_s'), 'held_commands': ps.get('held_commands'),
                 'steps': ps.get('steps'), 'lost': {t: list(v) for t, v in res.lost.items()},
                 'plant_error': (res.plant_error or '').splitlines()[-1:] or None, 'load_1min': load0,
                 'graph_cpu_s': cpu, 'graph_cpu_s_short_run': cpu_short,
                 'graph_cpu_per_sim_s_by_difference': cpu_per_sim,
                 'graph_cpu_per_sim_s': cpu_steady,
                 'graph_cpu_per_sim_s_by_process': steady and steady['per_process'],
                 'plant_cpu_per_sim_s': (ps['cpu_per_step_s'] / s.dt) if ps.get('cpu_per_step_s') else None,
                 # the goal: rtf >= 0.98, 0 held commands, nothing lost and late steps after
                 # the grace within twice the platform's own paced floor measured in the same run
                 'goal_met': bool(ps.get('real_time_factor') and ps['real_time_factor'] >= 0.98
                                  and not ps.get('held_commands') and late_ok and not res.lost),
                 'goal_rtf_held_met': bool(ps.get('real_time_factor') and ps['real_time_factor'] >= 0.98
                                           and ps.get('held_commands') == 0 and not res.lost),
                 'goal_cpu_met': bool(cpu_steady is not None and cpu_steady <= 1.0)}


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument('--reps', type=int, default=3, help='start-up and publish-cost repetitions')
    ap.add_argument('--lockstep-reps', type=int, default=5, help='interleaved lockstep / ping-pong runs (paired)')
    ap.add_argument('--skip-lockstep', action='store_true')
    ap.add_argument('--skip-startup', action='store_true')
    ap.add_argument('--skip-publish-cost', action='store_true')
    ap.add_argument('--seconds', type=float, default=3.0, help='steady-state seconds per lockstep/ping-pong run')
    ap.add_argument('--dt', type=float, default=None, help="lockstep control period [s] (default: the scenario's)")
    ap.add_argument('--realtime-duration', type=float, default=2.0)
    ap.add_argument('--skip-realtime', action='store_true')
    ap.add_argument('--scenarios', default='', help='comma-separated realtime scenarios (default: all)')
    ap.add_argument('--record-with', default='nodes',
                    help="realtime runs: comma-separated ways of recording, interleaved per scenario "
                         "(nodes: the nodes write their topics, the default of run --record; recorder: the old way)")
    ap.add_argument('--start-gate', default='on',
                    help="start-up runs: comma-separated on/off, interleaved (off: the harness's pre-gate order, "
                         "for the comparison; ADMT_ROS_NO_START_GATE=1)")
    ap.add_argument('--thread-priority', default='',
                    help="realtime runs: comma-separated plant thread_priority values, interleaved per scenario "
                         "(0: normal scheduling; default: the node's, SCHED_FIFO 50)")
    ap.add_argument('--command-wait', type=float, default=None,
                    help="realtime runs: the plant's command_wait (default: the node's, 5 periods)")
    ap.add_argument('--peer', choices=('ping', 'ping_model', 'pong', 'pong_law', 'cost_pub', 'cost_sub'), help=argparse.SUPPRESS)
    ap.add_argument('--subs', type=int, default=0, help=argparse.SUPPRESS)
    a = ap.parse_args()
    if a.peer in ('cost_pub', 'cost_sub'):
        return _cost_peer(a.peer, a.seconds, a.subs)
    if a.peer:
        return _peer(a.peer, a.seconds)
    out = {'benchmark': 'graph', 'load_1min_before': _load(), 'cores': os.cpu_count()}
    if not a.skip_lockstep:
        pp, pm, pw, ls = [], [], [], []
        for _ in range(a.lockstep_reps):              # interleaved
            pp.append(pingpong(a.seconds))
            pm.append(pingpong(a.seconds, 'ping_model'))
            pw.append(pingpong(a.seconds, 'ping_model', 'pong_law'))
            ls.append(lockstep(a.seconds, a.dt))
        import statistics
        rates = [r['round_trips_per_s'] for r in pp]
        lsr = [r['steps_per_s'] or 0.0 for r in ls]
        # paired: each lockstep run against the ping-pong run interleaved with it (the same moment of
        # the VM); the median of the per-run ratios, not the best of each side from different moments
        ratios = [x / y for x, y in zip(lsr, rates)]
        cpu_ratios = [p['cpu_per_round_trip_s'] / r['cpu_per_step_s'] for p, r in zip(pp, ls) if r['cpu_per_step_s']]
        model_ratios = [x / m['round_trips_per_s'] for x, m in zip(lsr, pm)]
        out['lockstep'] = {'dt': a.dt or 'scenario', 'runs': a.lockstep_reps, 'pingpong_round_trips_per_s': rates,
                           'plant_steps_per_s': lsr,
                           'paired_ratios': ratios, 'median_paired_ratio': statistics.median(ratios),
                           'goal': 'median paired ratio (lockstep steps/s over the bare ping-pong round trips/s) >= 0.8',
                           # CPU time per step of one side (the ping peer / the plant process): less
                           # sensitive to the VM's scheduling than the wall rates
                           'pingpong_cpu_per_round_trip_s': [r['cpu_per_round_trip_s'] for r in pp],
                           'plant_cpu_per_step_s': [r['cpu_per_step_s'] for r in ls],
                           'paired_cpu_ratios': cpu_ratios,
                           'median_paired_cpu_ratio': statistics.median(cpu_ratios) if cpu_ratios else None,
                           # the ping peer doing the plant's per-step work (no node): what the model costs
                           'pingpong_model_round_trips_per_s': [r['round_trips_per_s'] for r in pm],
                           'pingpong_model_cpu_per_round_trip_s': [r['cpu_per_round_trip_s'] for r in pm],
                           'median_paired_ratio_to_pingpong_model': statistics.median(model_ratios),
                           # both peers doing their node's per-step work (the model's step, the
                           # reference and the law, the codecs and finiteness checks) and nothing
                           # else: the ceiling of the lockstep ratio for nodes with no machinery
                           'pingpong_work_round_trips_per_s': [r['round_trips_per_s'] for r in pw],
                           'paired_work_ratios': [w['round_trips_per_s'] / y for w, y in zip(pw, rates)],
                           'median_paired_work_ratio': statistics.median(
                               w['round_trips_per_s'] / y for w, y in zip(pw, rates))}
        print(json.dumps({'lockstep': out['lockstep']}), file=sys.stderr, flush=True)   # kept if a later part fails
    if not a.skip_startup:
        out['startup'] = startup(a.reps, gates=tuple(a.start_gate.split(',')))
    if not a.skip_publish_cost:
        out['publish_cost'] = publish_cost(a.seconds, a.reps)
    out['platform'] = platform(a.seconds)
    if not a.skip_realtime:
        out['realtime_record'] = realtime(a.realtime_duration, [n for n in a.scenarios.split(',') if n] or None,
                                          a.command_wait, variants=tuple(a.record_with.split(',')),
                                          floor=out['platform']['paced_late_steps_per_s'],
                                          priorities=tuple(int(p) for p in a.thread_priority.split(',') if p) or (None,))
        out['realtime_record_command_wait'] = a.command_wait if a.command_wait is not None else 'node default (5)'
    out['load_1min_after'] = _load()
    print(json.dumps(out, indent=2))


if __name__ == '__main__':
    sys.exit(main())
