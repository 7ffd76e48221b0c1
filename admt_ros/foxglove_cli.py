"""The ``--foxglove`` options of ``admt-ros run`` and ``admt-ros replay`` (no rclpy here).

They start a ``foxglove_server`` node beside the graph (``admt_ros.ros.foxglove_server``):
the run prints its ``ws://`` address, to paste into Foxglove (Open connection > Foxglove
WebSocket). The port is checked before anything starts: a port in use is one line, exit 2.
"""
from __future__ import annotations

import json
import socket


def add_arguments(p):
    g = p.add_argument_group('live view (Foxglove WebSocket; docs/foxglove.md)')
    g.add_argument('--foxglove', action='store_true',
                   help='serve the graph live to Foxglove (a foxglove_server node; its ws:// address is printed)')
    g.add_argument('--foxglove-host', default='127.0.0.1', metavar='ADDR',
                   help='address the view binds (default 127.0.0.1; 0.0.0.0 serves every interface)')
    g.add_argument('--foxglove-port', type=_port, default=8765, metavar='PORT', help='TCP port (default 8765)')
    g.add_argument('--foxglove-topics', action='append', default=[], metavar='TOPIC',
                   help='forward only these topics (repeatable; default every topic)')
    g.add_argument('--foxglove-rate', type=_rate, default=0.0, metavar='HZ',
                   help='forward at most HZ messages per second and topic, for display (default: every message)')


def _port(v):
    import argparse
    try:
        n = int(v)
    except ValueError:
        n = -1
    if not 0 <= n <= 65535:
        raise argparse.ArgumentTypeError(f'must be a TCP port, an integer 0..65535 (got {v!r})')
    return n


def _rate(v):
    import argparse
    try:
        x = float(v)
    except ValueError:
        x = -1.0
    if not x >= 0:
        raise argparse.ArgumentTypeError(f'must be a rate >= 0 Hz (0: every message; got {v!r})')
    return x


def check_port(host: str, port: int) -> None:
    """ParameterError (one line) when ``host:port`` cannot be served (in use, no such address)."""
    from .core.params import ParameterError
    if port == 0:
        return
    s = socket.socket(socket.AF_INET6 if ':' in host else socket.AF_INET, socket.SOCK_STREAM)
    try:
        s.bind((host, port))
    except OSError as exc:
        why = 'is in use (another foxglove_server or bridge?); choose another with --foxglove-port' \
            if exc.errno == 98 else f'cannot be served: {exc.strerror}'
        raise ParameterError('--foxglove-port', f'{host}:{port} {why}') from None
    finally:
        s.close()


def server_params(args) -> dict | None:
    """The foxglove_server parameters from the options (None without --foxglove); the port is
    checked first."""
    if not getattr(args, 'foxglove', False):
        return None
    from .core.graph import check_topic
    for t in args.foxglove_topics:
        check_topic('--foxglove-topics', t)
    check_port(args.foxglove_host, args.foxglove_port)
    out = {'host': args.foxglove_host, 'port': int(args.foxglove_port), 'rate': float(args.foxglove_rate)}
    if args.foxglove_topics:
        out['topics'] = list(args.foxglove_topics)
    return out


def ros_args(params: dict) -> list:
    """``--ros-args -p ...`` of a foxglove_server with these parameters (values JSON-quoted)."""
    out = ['--ros-args']
    for k, v in params.items():
        out += ['-p', f'{k}:={json.dumps(v)}']
    return out
