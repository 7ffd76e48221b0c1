"""`admt-ros`: run, list, analyze, replay and repair what admt_ros simulates; reproduce the papers; sweep parameters.

Each sub-command lives in its own module exposing ``add_arguments(parser)`` and
``run(args) -> int``; this file only dispatches (imports are lazy, so ``admt-ros
reproduce continuum`` never imports rclpy).
"""
from __future__ import annotations

import argparse
import difflib
import importlib
import re
import sys

COMMANDS = {
    'list': ('admt_ros.scenario_cli', 'list the shipped scenarios with their descriptions'),
    'run': ('admt_ros.harness_cli', 'run a scenario as a ROS graph (lockstep or realtime)'),
    'analyze': ('admt_ros.analysis.cli', 'tracking MSE / Sperling / four-bar analysis of a bag'),
    'compare': ('admt_ros.compare_cli', 'recorded runs side by side: metrics table, overlay and difference plots'),
    'replay': ('admt_ros.replay_cli', 'replay a recorded bag onto the ROS graph'),
    'bag': ('admt_ros.bag.bag_cli', 'bag utilities (info, reindex, convert)'),
    'synth': ('admt_ros.synthesis.cli', 'mechanism synthesis (four-bar function generation)'),
    'draw': ('admt_ros.analysis.draw', "PNG of a plant's MarkerArray drawing at chosen times (no RViz needed)"),
    'validate': ('admt_ros.validate_cli', 'check scenario and study files without running them (docs/scenarios.md)'),
    'warmup': ('admt_ros.warmup_cli', 'compile and cache the numba kernels the nodes use, once after an install'),
    'sweep': ('admt_ros.sweep_cli', 'run a parameter study (config/studies/*.yaml) locally or on a Dask cluster'),
}
REPRODUCE = {
    'continuum': 'continuum arm, SMBSC vs FL: case studies 1-3 and Table 2',
    'prr3': '3PRR rehabilitation robot: fuzzy (and SMBSC, FL) tracking with the 20 N load',
    'fourbar': 'four-bar with clearance and compliant joints: Table 4',
    'train': 'passenger and freight Sperling indices vs speed and track class',
    'hunting': 'wheel-rail creep: Klingel, critical speeds, limit cycles, Y/Q and Prud\'homme vs speed',
}


def _module(path):
    try:
        return importlib.import_module(path)
    except ModuleNotFoundError as exc:
        if exc.name and path.startswith(exc.name):
            return None
        raise


class Parser(argparse.ArgumentParser):
    """argparse with one-line errors: the flag, what it allows, the closest name when misspelt."""

    def error(self, message):
        m = re.search(r"invalid choice: '([^']*)' \(choose from (.*)\)", message)
        if m:
            names = re.findall(r"'([^']*)'", m.group(2))
            close = difflib.get_close_matches(m.group(1), names, n=1, cutoff=0.5)
            if close:
                message += f'; did you mean {close[0]!r}?'
        self.exit(2, f'{self.prog}: error: {message} (`{self.prog} --help` lists the options)\n')

    def unknown(self, extra: list[str]):
        """Refuse unrecognised arguments, naming the closest flag of this (sub-)command."""
        flags = sorted({o for a in self._actions for o in a.option_strings if o.startswith('--')})
        hints = []
        for x in extra:
            flag = x.split('=', 1)[0]
            close = difflib.get_close_matches(flag, flags, n=1, cutoff=0.6) if flag.startswith('-') else []
            hints += [f'{flag} -> {close[0]}'] if close else []
        self.error('unrecognized arguments: ' + ' '.join(extra) + (f"; did you mean {', '.join(hints)}?" if hints else ''))


def _version() -> str:
    from . import __version__
    return f'admt-ros {__version__} (python {sys.version.split()[0]})'


def _selected(argv) -> tuple:
    """(command, reproduce target) named on the command line, else None: only their modules need
    importing (the other sub-commands get a parser without their arguments). `admt-ros run` then
    spawns its nodes without first importing analysis, synthesis, sweep and bag modules (0.1-0.3 s
    of its start-up, more under load)."""
    toks = [a for a in (sys.argv[1:] if argv is None else argv)]
    pos = [a for a in toks if not a.startswith('-')]
    if not pos or any(a in ('-h', '--help', '--version') for a in toks[:toks.index(pos[0])]):
        return None, None
    cmd = pos[0] if pos[0] in COMMANDS or pos[0] == 'reproduce' else None
    target = pos[1] if cmd == 'reproduce' and len(pos) > 1 and pos[1] in REPRODUCE else None
    return cmd, target


def build_parser(argv=None, lazy: bool = False) -> argparse.ArgumentParser:
    """The whole parser; ``lazy``: import only the modules of the command ``argv`` names."""
    cmd, target = _selected(argv) if lazy else (None, None)
    ap = Parser(
        prog='admt-ros', description=__doc__.splitlines()[0],
        epilog='commands: ' + ', '.join(list(COMMANDS) + ['reproduce']) + '; `admt-ros COMMAND --help` for each.')
    ap.add_argument('--version', action='version', version=_version(), help='print the version and exit')
    sub = ap.add_subparsers(dest='command', required=True, metavar='COMMAND')
    for name, (mod, help_) in COMMANDS.items():
        if cmd is not None and name != cmd:
            sub.add_parser(name, help=help_, description=help_)
            continue
        m = _module(mod)
        if m is None:
            continue
        p = sub.add_parser(name, help=help_, description=help_)
        m.add_arguments(p)
        p.set_defaults(_run=m.run, _parser=p)
    rp = sub.add_parser('reproduce', help="reproduce a paper's results in batch mode (no ROS graph)",
                        description="Reproduce a paper's results in batch mode: " + '; '.join(
                            f'{k}: {v}' for k, v in REPRODUCE.items()))
    rsub = rp.add_subparsers(dest='target', required=True, metavar='TARGET')
    for name, help_ in REPRODUCE.items():
        if cmd is not None and (cmd != 'reproduce' or (target is not None and name != target)):
            rsub.add_parser(name, help=help_, description=help_)
            continue
        m = _module(f'admt_ros.reproduce.{name}')
        if m is None:
            continue
        p = rsub.add_parser(name, help=help_, description=help_)
        m.add_arguments(p)
        p.set_defaults(_run=m.run, _parser=p)
    return ap


def main(argv=None) -> int:
    if argv is None:                 # the console script (a test calls main([...]) in its own process)
        from .ros.entry import skip_coverage_import
        skip_coverage_import()       # numba's import of coverage, when coverage does not measure us
    from .core.timeline import mark
    mark('cli: main')
    from .core.params import ParameterError
    ap = build_parser(argv, lazy=True)
    args, extra = ap.parse_known_args(argv)
    if extra:
        getattr(args, '_parser', ap).unknown(extra)
    mark('cli: parsed')
    try:
        return int(args._run(args) or 0)
    except ParameterError as exc:
        name = str(getattr(exc, 'name', ''))
        prog = args._parser.prog if name.startswith('--') or name.isupper() else 'admt-ros'
        print(f'{prog}: error: {exc}', file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        return 130
    except BrokenPipeError:          # `admt-ros list | head`: the reader went away, not an error
        import os
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 0


if __name__ == '__main__':
    sys.exit(main())
