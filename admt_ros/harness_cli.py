"""`admt-ros run SCENARIO`: run a scenario as a ROS graph (no launch files needed).

Exit status: 0 ok; 1 the graph failed (a node died, timeout); 2 bad input or a domain that
already runs admt_ros nodes; 3 the plant stopped on a model error; 4 the lockstep plant timed
out waiting for commands or the controller died; 5 messages were lost (recording or collection
incomplete); 6 the recorder died; 7 the plant refused commands under the bound controller's name
that it never sends while another node publishes on the command topic (impersonation).
"""
from __future__ import annotations

import json
import re
import sys
from pathlib import Path

import numpy as np
from .core.cliargs import int_range, positive
from .ros.stepping import IMPERSONATED_EXIT


def add_arguments(p):
    p.add_argument('scenario', help='scenario name in config/scenarios/ or a path to a scenario YAML')
    p.add_argument('--duration', type=positive('s'), help='override the scenario duration [s]')
    p.add_argument('--dt', type=positive('s'), help='override the control period [s]')
    p.add_argument('--mode', choices=('subprocess', 'inprocess'), default='subprocess',
                   help='each node its own process (default), or all nodes in this process')
    p.add_argument('--single-process', dest='mode', action='store_const', const='inprocess',
                   help="the same as --mode inprocess: the graph's nodes (plant, controller, recorder) in this "
                        'process and one EventsExecutor (no process start-ups, no DDS serialisation between '
                        'processes; one core)')
    p.add_argument('--time-mode', choices=('lockstep', 'realtime'), help='override the time mode')
    p.add_argument('--record', metavar='DIR', help='record every topic of the graph to a rosbag2/MCAP bag in DIR '
                                                  '(the signals are then read back from the bag)')
    p.add_argument('--record-with', choices=('nodes', 'recorder'), default='nodes',
                   help='with --record: nodes (default) the plant and controller write their own topics and the '
                        'parts are merged into DIR at the end, the recorder takes /diagnostics only; recorder: '
                        'the bag_recorder process subscribes every topic (the way before issue 23)')
    p.add_argument('--compare-batch', action='store_true', help='also run the batch path and report the largest difference')
    p.add_argument('--json', metavar='PATH', help="write a summary as JSON ('-': to standard output, and the "
                                                  'human summary to standard error)')
    p.add_argument('--domain-id', type=int_range(0, 232, 'a ROS domain id'), default=None,
                   help='ROS_DOMAIN_ID of the graph (default: $ROS_DOMAIN_ID if set, else a free one); '
                        'discovery stays on localhost; a domain with admt_ros nodes already running is refused')
    from . import foxglove_cli
    foxglove_cli.add_arguments(p)


def summarize(s, args, res) -> dict:
    """The run's summary: the plant's own figures (its 'finished' status) and the counts."""
    sig = res.signals
    n = len(sig)
    ps = res.plant_stats
    summary = {'scenario': s.name, 'mode': args.mode, 'time_mode': args.time_mode or s.mode, 'samples': n,
               'sim_time_s': float(sig.t[-1]) if n else 0.0, 'wall_time_s': res.wall_time_s,
               # this process's start (interpreter, CLI imports) -> the plant's first step; what
               # bench/bench_graph.py reports too (it reads this field); harness_startup_s starts at
               # the harness call
               'startup_s': _startup_s(res), 'harness_startup_s': res.startup_s,
               'plant_cpu_to_first_step_s': ps.get('cpu_to_first_step_s'),
               'steps_per_s': ps.get('steps_per_s'), 'real_time_factor': ps.get('real_time_factor'),
               'late_steps': ps.get('late_steps'), 'late_steps_after_grace': ps.get('late_steps_after_grace'),
               'max_lateness_s': ps.get('max_lateness_s'), 'held_commands': ps.get('held_commands'),
               'rejected_commands': ps.get('rejected_commands'), 'foreign_commands': ps.get('foreign_commands'),
               'foreign_commands_seen': getattr(res, 'foreign_commands_seen', 0),
               'stray_publishers': list(getattr(res, 'stray_publishers', []) or []),
               'plant_exit_stuck_s': getattr(res, 'plant_exit_stuck_s', None),
               'stale_commands': ps.get('stale_commands'),
               'plant_error': res.plant_error, 'returncodes': res.returncodes,
               'topics': dict(res.received), 'topics_source': 'bag' if res.record_dir else 'collected',
               'lost': {t: {'reported': a, 'received': b} for t, (a, b) in res.lost.items()}}
    if summary['time_mode'] == 'realtime':       # ros/scheduling.py: SCHED_FIFO, refused or given back
        cs = res.controller_stats
        summary['scheduling'] = {'plant': ps.get('scheduling'), **({'controller': cs.get('scheduling')} if cs else {})}
    if res.record_dir:
        summary['record_with'] = res.record_with
        summary['record_merge_problems'] = list((res.record_merge or {}).get('problems', []))
    if res.viewer_stats:
        v = res.viewer_stats
        summary['foxglove'] = {k: v.get(k) for k in ('address', 'clients_total', 'forwarded', 'dropped', 'decimated',
                                                     'service_calls')}
    # the model's own faults ('fault:<name>' in its diagnostics, e.g. the train's derailment)
    summary['plant_faults'] = {k[6:]: v for k, v in ps.items() if k.startswith('fault:')}
    if sig.q_ref is not None and n:
        summary['joint_mse'] = [float(v) for v in np.nanmean((sig.q - sig.q_ref) ** 2, axis=0)]
    return summary


def _startup_s(res):
    from .harness import process_start_epoch
    t0 = process_start_epoch()
    return res.first_step_wall - t0 if res.first_step_wall is not None and t0 is not None else res.startup_s


def _g(v, unit='', sig=4) -> str:
    from .analysis.fmt import num
    return 'n/a' if v is None else num(v, sig) + (f' {unit}' if unit else '')


def human_summary(s, summary: dict, sig) -> list[str]:
    """A few lines a person reads: what ran, the key metric, the batch difference, the
    real-time figures and every fault count that is not zero (the full record: --json)."""
    ctrl = f' + {s.controller.kind}' if s.controller else ' (no controller)'
    ref = f', reference {s.reference.kind}' if s.reference else ''
    out = [f"ran {s.name}: {s.plant.kind}{ctrl}{ref}; {summary['time_mode']}, nodes {summary['mode']}; "
           f"{_g(summary['sim_time_s'], 's')} simulated ({summary['samples']} samples) in "
           f"{_g(summary['wall_time_s'], 's', 3)} wall (start-up {_g(summary['startup_s'], 's', 3)})"]
    n = len(sig)
    for rname, r in (sig.ref_task or {}).items():       # task-space tracking (the papers' figure)
        name = rname.removesuffix('_reference')
        y = (sig.outputs or {}).get(name)
        if y is not None and n and np.shape(y) == np.shape(r):
            e2 = np.nansum((np.asarray(y) - np.asarray(r)) ** 2, axis=1)
            out.append(f'tracking {name}: mean |e|^2 = {_g(float(np.nanmean(e2)))}, '
                       f'max |e| = {_g(float(np.sqrt(np.nanmax(e2))))} (SI units of {name})')
    mse = summary.get('joint_mse')
    if mse:
        k = int(np.nanargmax(mse))
        names = list(sig.joint_names) or [str(i) for i in range(len(mse))]
        out.append(f'tracking joints: MSE per joint {", ".join(f"{a}={_g(v, sig=3)}" for a, v in zip(names, mse))} '
                   f'(largest: {names[k]})')
    d = summary.get('max_abs_diff_vs_batch')
    if d is not None:
        same = 'the graph and the batch path agree' if d['q'] <= 1e-9 else 'the graph and the batch path differ'
        out.append(f"batch path: max |q_graph - q_batch| = {_g(d['q'])}, max |u_graph - u_batch| = {_g(d['u'])} "
                   f'({same}{"; lockstep should give 0" if d["q"] > 1e-9 and summary["time_mode"] == "lockstep" else ""})')
    rt = f"real time: {_g(summary['steps_per_s'], 'steps/s', 3)}, real-time factor {_g(summary['real_time_factor'], sig=3)}"
    if summary['time_mode'] == 'realtime':
        rt += (f"; late steps {summary['late_steps']} ({summary['late_steps_after_grace']} after the start-up grace), "
               f"max lateness {_g(summary['max_lateness_s'], 's', 3)}, held commands {summary['held_commands']}")
        sched = {k: v for k, v in (summary.get('scheduling') or {}).items() if v}
        if sched:
            rt += '; scheduling ' + ', '.join(f'{k} {v}' for k, v in sched.items())
    out.append(rt)
    faults = {k: summary.get(k) for k in ('rejected_commands', 'foreign_commands', 'stale_commands',
                                          'foreign_commands_seen')}
    if summary['time_mode'] != 'realtime':
        faults.update(late_steps=summary.get('late_steps'), held_commands=summary.get('held_commands'))
    faults.update({f'plant {k}': v for k, v in (summary.get('plant_faults') or {}).items()})
    bad = {k: v for k, v in faults.items() if v}
    if bad:
        out.append('faults: ' + ', '.join(f'{k.replace("_", " ")} {v}' for k, v in bad.items()))
    if summary.get('plant_error'):
        out.append(f"plant stopped: {summary['plant_error']}")
    rcs = {k: v for k, v in (summary.get('returncodes') or {}).items() if v}
    if rcs:
        out.append('nodes that exited non-zero: ' + ', '.join(f'{k} ({v})' for k, v in rcs.items()))
    return out


def _echo(line: str):
    """A node's WARN/ERROR line as it comes; a node's one-line fatal ``<node>: error: ...`` is
    not echoed: the run's own error quotes it (a NaN gain used to print the same line twice)."""
    if not re.match(r'^[A-Za-z0-9_]+: error: ', line):
        print(line, file=sys.stderr, flush=True)


def run(args) -> int:
    from .core import scenario as scn
    from .harness import GraphConflict, NodeDied, run_scenario
    import os
    # kinds by name only: the nodes start before this process imports a model (the
    # reference kind and every parameter are checked by graph.build right after)
    s = scn.load(args.scenario, check_kinds=args.mode == 'inprocess')
    if s.controller is not None:        # a law without gains for this plant: refuse before any node starts
        from .core import registry
        ccls = registry.controller_class(s.controller.kind)
        given = set(s.controller.resolved_params(s.controller_node)) | set(ccls.GAINS_FOR.get(s.plant.kind, {}))
        missing = [g for g in getattr(ccls, 'PLANT_GAINS', ()) if g not in given]
        if missing:
            from .core.params import ParameterError
            raise ParameterError(missing[0], f'the {s.controller.kind} law has no default gains for plant '
                                 f'{s.plant.kind!r}: give {", ".join(ccls.PLANT_GAINS)} in the scenario\'s '
                                 'controller.params (one value, or one per input)')
    duration = args.duration if args.duration is not None else s.duration
    dt = args.dt if args.dt is not None else s.dt
    if dt is not None and dt > duration:
        from .core.params import ParameterError
        raise ParameterError('--dt' if args.dt is not None else '--duration',
                             f'the control period dt = {dt:g} s must not exceed the duration {duration:g} s')
    from .core.outpaths import check_output
    if args.record:                   # before the graph starts, not after the whole run
        check_output('--record', args.record, 'dir')
        rec = Path(args.record)
        if rec.is_dir() and any(rec.iterdir()):
            from .core.params import ParameterError
            raise ParameterError('--record', f'bag directory {rec} exists and is not empty (choose a new one)')
    if args.json and args.json != '-':
        check_output('--json', args.json, 'file')
    dom = args.domain_id if args.domain_id is not None else (
        int(os.environ['ROS_DOMAIN_ID']) if os.environ.get('ROS_DOMAIN_ID', '').isdigit() else None)
    from .foxglove_cli import server_params
    fox = server_params(args)
    try:
        res = run_scenario(s, mode=args.mode, duration=args.duration, dt=args.dt, record_dir=args.record,
                           time_mode=args.time_mode, domain_id=dom, foxglove=fox,
                           echo=_echo, record_with=args.record_with)
    except GraphConflict as exc:
        print(f'admt-ros run: error: {exc}', file=sys.stderr)
        return 2
    except NodeDied as exc:             # one line; statuses in docs/conventions.md
        print(f'admt-ros run: error: {exc}', file=sys.stderr)
        return {'controller': 4, 'recorder': 6}.get(exc.role, 1)
    except (RuntimeError, TimeoutError) as exc:
        print(f'admt-ros run: error: {exc}', file=sys.stderr)
        return 1
    summary = summarize(s, args, res)
    sig = res.signals
    n = len(sig)
    if args.compare_batch:
        b = scn.run_batch(s.with_overrides(duration=args.duration, dt=args.dt))
        m = min(len(b), n)
        summary['max_abs_diff_vs_batch'] = {'q': float(np.max(np.abs(sig.q[:m] - b.q[:m]))),
                                            'u': float(np.nanmax(np.abs(sig.u[:m] - b.u[:m]))) if sig.u.size else 0.0}
    out = sys.stderr if args.json == '-' else sys.stdout        # standard output is the JSON's
    for line in human_summary(s, summary, sig):
        print(line, file=out)
    src = f'read from the bag {args.record}' if args.record else 'collected'
    print(f'messages per topic ({src}):', file=out)
    for t, c in sorted(res.received.items()):
        rep = res.expected.get(t)
        print(f'  {t}: {c}' + (f' (reported published: {rep})' if rep is not None and rep != c else ''), file=out)
    strays = getattr(res, 'stray_publishers', []) or []
    if strays:
        print(f'admt-ros run: warning: {", ".join(strays)} also published on {res.spec.ns}/effort_command '
              f'(the bound controller is {res.spec.controller.fqn}); their commands are not in the signals',
              file=sys.stderr)
    stray = max(getattr(res, 'foreign_commands_seen', 0) or 0, summary.get('foreign_commands') or 0)
    if stray:
        print(f'admt-ros run: warning: {stray} commands on {res.spec.ns}/effort_command did not come from the '
              f'bound controller {res.spec.controller.fqn if res.spec.controller else "(none)"} (a stray '
              'publisher on the graph); they are not in the signals', file=sys.stderr)
    stuck = getattr(res, 'plant_exit_stuck_s', None)
    if stuck is not None:
        print(f'admt-ros run: warning: the plant {res.spec.plant.fqn} reported its end but its process was still '
              f'running {stuck:.0f} s later; it was stopped (the results are complete)', file=sys.stderr)
    for line in (getattr(res, 'record_merge', None) or {}).get('problems', []):
        print(f'admt-ros run: warning: merging the bag {args.record}: {line}', file=sys.stderr)
    for t, (a, b) in res.lost.items():
        print(f'admt-ros run: warning: {t}: {b} of the {a} messages its publishers reported '
              f'{"are in the bag" if args.record else "arrived"} ({a - b} lost)', file=sys.stderr)
    if summary.get('foxglove', {}).get('dropped'):
        print(f'admt-ros run: warning: the Foxglove view dropped {summary["foxglove"]["dropped"]} frames '
              '(its sender queue was full; --foxglove-rate decimates instead)', file=sys.stderr)
    if fox is not None and not res.viewer_stats:
        print('admt-ros run: warning: no final status came from the foxglove_server (its counts are unknown)',
              file=sys.stderr)
    if args.json:
        text = json.dumps(summary, indent=2, default=str)
        if args.json == '-':
            print(text, flush=True)
        else:
            Path(args.json).parent.mkdir(parents=True, exist_ok=True)
            Path(args.json).write_text(text)
    if res.plant_error is not None:
        if res.plant_exit == IMPERSONATED_EXIT:       # the plant refused commands it cannot attribute
            print(f'admt-ros run: error: {res.plant_error}', file=sys.stderr)
            return IMPERSONATED_EXIT
        return 4 if res.plant_exit == 4 else 3
    return 5 if res.lost else 0
