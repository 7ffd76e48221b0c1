"""``admt-ros replay DIR``: play a bag onto the ROS graph (runs the bag_player node).

Topic, remap, step and ack names are checked here (one-line error naming the option,
exit 2) and passed to the node JSON-quoted, so no name can break the parameter parser.
"""
from __future__ import annotations

import json

from .core.cliargs import int_range, non_negative, positive
from .core.graph import check_topic


def add_arguments(p):
    p.add_argument('bag', help='bag directory or .mcap file')
    p.add_argument('--rate', type=positive(), default=1.0, help='speed factor (default 1)')
    p.add_argument('--fast', action='store_true', help='as fast as possible, in log-time order')
    p.add_argument('--clock', action='store_true', help='publish /clock from the recorded sim time')
    p.add_argument('--topic', action='append', default=[], help='play only these topics (repeatable)')
    p.add_argument('--remap', action='append', default=[], metavar='FROM:=TO', help='remap a topic')
    p.add_argument('--loop', action='store_true', help='start again at the end of the bag')
    p.add_argument('--start-offset', type=non_negative('s'), default=0.0, metavar='S', help='skip the first S seconds of the bag')
    p.add_argument('--start-paused', action='store_true',
                   help='start paused; resume with the ~/resume service or step with ~/step')
    p.add_argument('--wait-for-subscribers', type=int_range(0), default=0, metavar='N',
                   help='wait until every played topic has N subscribers (default 0: start at once)')
    p.add_argument('--step-topic', default='', help='wait for an acknowledgement after each message here')
    p.add_argument('--ack-topic', default='', help='topic whose header stamp acknowledges --step-topic')
    from . import foxglove_cli
    foxglove_cli.add_arguments(p)


def _list(v):
    return json.dumps([str(x) for x in v])


def run(args) -> int:
    from .core.params import ParameterError
    from .ros.player import main
    for t in args.topic:
        check_topic('--topic', t)
    for r in args.remap:
        if ':=' not in r:
            raise ParameterError('--remap', f"entries must be 'FROM:=TO' (got {r!r})")
        a, b = r.split(':=', 1)
        check_topic('--remap', a)
        check_topic('--remap', b)
    for opt, v in (('--step-topic', args.step_topic), ('--ack-topic', args.ack_topic)):
        if v:
            check_topic(opt, v)
    if bool(args.step_topic) != bool(args.ack_topic):
        raise ParameterError('--step-topic', 'needs --ack-topic (and the other way round)')
    if not args.rate > 0 or args.rate != args.rate:
        raise ParameterError('--rate', f'must be > 0 (got {args.rate})')
    ros = ['--ros-args', '-p', f'bag:={json.dumps(str(args.bag))}', '-p', f'rate:={float(args.rate)}',
           '-p', f'fast:={str(args.fast).lower()}', '-p', f'clock:={str(args.clock).lower()}',
           '-p', f'loop:={str(args.loop).lower()}', '-p', f'start_offset:={float(args.start_offset)}',
           '-p', f'start_paused:={str(args.start_paused).lower()}',
           '-p', f'wait_for_subscribers:={int(args.wait_for_subscribers)}']
    if args.topic:
        ros += ['-p', f'topics:={_list(args.topic)}']
    if args.remap:
        ros += ['-p', f'remap:={_list(args.remap)}']
    if args.step_topic:
        ros += ['-p', f'step_topic:={json.dumps(args.step_topic)}', '-p', f'ack_topic:={json.dumps(args.ack_topic)}']
    from .foxglove_cli import server_params
    fox = server_params(args)
    if fox is None:
        return main(ros)
    return _with_view(fox, lambda: main(ros))


def _with_view(params, play) -> int:
    """Play with a foxglove_server process beside the player (same domain), stopped at the end;
    its start line (the ws:// address) and its summary go to this terminal."""
    import os
    import signal
    import subprocess
    from .core import scenario as scn
    from .foxglove_cli import ros_args
    from .harness import node_command
    env = dict(os.environ, PYTHONUNBUFFERED='1', **scn.dds_profile_env())
    view = subprocess.Popen(node_command('foxglove_server') + ros_args(params), env=env, stdin=subprocess.DEVNULL)
    try:
        rc = play()
    finally:
        if view.poll() is None:
            view.send_signal(signal.SIGINT)
        try:
            view.wait(timeout=15)
        except subprocess.TimeoutExpired:
            view.kill()
            view.wait()
    if view.returncode not in (0, -signal.SIGINT):
        print(f'admt-ros replay: error: the foxglove_server exited with {view.returncode}', flush=True)
        return rc or 1
    return rc
