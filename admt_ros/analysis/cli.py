"""``admt-ros analyze DIR``: offline analysis of a recorded bag (no ROS graph).

Prints a short summary, writes ``--json`` / ``--markdown`` reports and ``--plots`` PNGs.
Damaged bags are analysed as far as they can be read; problems are listed, never a
traceback. Exit status: 0 ok, 1 nothing analysable / missing requested topic, 2 bad args.

Per-plant sections: append an ``Analyzer`` to ``ANALYZERS`` (see analysis/report.py), e.g.::

    from admt_ros.analysis.cli import ANALYZERS, Analyzer
    ANALYZERS.append(Analyzer('fourbar', r'^/fourbar/', my_func))
"""
from __future__ import annotations

import sys
from pathlib import Path

from .report import ANALYZERS, Analyzer, Options, build_report, summary_lines, to_json, to_markdown  # noqa: F401
from ..core.cliargs import non_negative, positive

# modules that register per-plant analyzers on import (missing ones are ignored)
ANALYZER_MODULES = ['admt_ros.analysis.fourbar_bag']


def _load_plugins():
    import importlib
    for m in ANALYZER_MODULES:
        try:
            importlib.import_module(m)
        except ImportError:
            pass


def add_arguments(p):
    p.add_argument('bag', help='bag directory (with or without metadata.yaml) or .mcap file')
    p.add_argument('--json', metavar='PATH', help='write the JSON report here')
    p.add_argument('--markdown', metavar='PATH', help='write a Markdown report here')
    p.add_argument('--plots', metavar='DIR', help='write PNG plots into this directory')
    p.add_argument('--topic', action='append', default=[], metavar='TOPIC',
                   help='restrict to these topics (repeatable); a missing one is an error')
    p.add_argument('--sperling-topic', action='append', default=[], metavar='TOPIC',
                   help='acceleration topics for Sperling (default: all Imu / named channels)')
    p.add_argument('--sperling-method', choices=['spectral', 'psd'], default='spectral',
                   help='Sperling form: spectral (Eq. 1 on the FFT, default) or psd (Eq. 2 on the Welch PSD)')
    p.add_argument('--window', type=non_negative('s'), default=5.0, metavar='S',
                   help='Sperling window length in s (0: whole record only; default 5)')
    p.add_argument('--band', type=float, nargs=2, default=(0.5, 30.0), metavar=('LO', 'HI'),
                   help='Sperling frequency band in Hz (default 0.5 30)')
    p.add_argument('--start', type=float, default=None, metavar='S',
                   help='ignore messages stamped before S seconds (e.g. a start-up transient)')
    p.add_argument('--end', type=float, default=None, metavar='S', help='ignore messages stamped after S seconds')
    p.add_argument('--settle-tol', type=positive(), default=1e-3, metavar='TOL',
                   help='settling band in the signal\'s SI unit (m or rad; default 1e-3, as reproduce)')
    p.add_argument('--settle-rel', type=non_negative(), default=0.0, metavar='F',
                   help='settling band as a fraction of the reference span instead (e.g. 0.02)')
    p.add_argument('--max-gap', type=float, default=0.05, metavar='F',
                   help='refuse to resample/interpolate a stream missing more than this fraction of its samples '
                        '(default 0.05)')
    p.add_argument('--quiet', action='store_true', help='print only the summary tables (not the list of files written)')


def analyze(bag, opt: Options | None = None, topics=None, t_start=None, t_end=None):
    """(report dict, SeriesStore) for a bag path; raises BagError only if unreadable."""
    from ..bag.reader import BagReader
    from .tracking import SeriesStore
    _load_plugins()
    r = BagReader(bag)
    want = list(topics or [])
    for t in want + list((opt.sperling_topics if opt else ()) or ()):
        r.require(t)
    store = SeriesStore.from_reader(r, topics=want or None, t_start=t_start, t_end=t_end)
    rep = build_report(store, opt, bag=str(bag), problems=r.problems)
    return rep, store


def run(args) -> int:
    from ..bag.writer import BagError
    from ..core.params import ParameterError
    from .definitions import Settling
    try:
        if not 0 <= args.max_gap < 1:
            raise ParameterError('max-gap', f'must be a fraction 0 <= F < 1 (got {args.max_gap!r})')
        opt = Options(sperling_topics=tuple(args.sperling_topic), sperling_method=args.sperling_method,
                      sperling_window_s=args.window, band=tuple(args.band),
                      settling=Settling(args.settle_tol, args.settle_rel), max_gap_fraction=args.max_gap)
        from ..core.outpaths import check_output
        for flag, path, kind in (('--json', args.json, 'file'), ('--markdown', args.markdown, 'file'),
                                 ('--plots', args.plots, 'dir')):
            if path is not None:
                check_output(flag, path, kind)          # before the bag is read, not after
    except ParameterError as exc:
        print(f'admt-ros analyze: error: {exc}', file=sys.stderr)
        return 2
    try:
        rep, store = analyze(args.bag, opt, args.topic, args.start, args.end)
    except BagError as exc:
        print(f'admt-ros analyze: error: {exc}', file=sys.stderr)
        return 1
    for p in rep['problems']:
        print(f'admt-ros analyze: warning: {p}', file=sys.stderr)
    written = []
    if args.json:
        Path(args.json).parent.mkdir(parents=True, exist_ok=True)
        Path(args.json).write_text(to_json(rep))
        written.append(f'JSON report {args.json}')
    if args.markdown:
        Path(args.markdown).parent.mkdir(parents=True, exist_ok=True)
        Path(args.markdown).write_text(to_markdown(rep))
        written.append(f'Markdown report {args.markdown}')
    if args.plots:
        from .plots import make_plots
        notes: list = []
        files = make_plots(store, rep, args.plots, opt, notes)
        for n in notes:
            print(f'admt-ros analyze: note: {n}', file=sys.stderr)
        written.append(f'{len(files)} plots in {args.plots}')
    for line in summary_lines(rep):
        print(line)
    if not args.quiet:
        print('written: ' + '; '.join(written) if written else
              'nothing written (the full report: --json PATH, --markdown PATH; plots: --plots DIR)')
    nothing = not (rep['tracking'] or rep['sperling'] or rep['effort'] or
                   any(a.name in rep for a in ANALYZERS))
    if nothing:
        print('admt-ros analyze: nothing to analyse (no state/reference pairs, efforts or '
              'acceleration topics); topics: ' + ', '.join(sorted(store.series) or ['(none)']),
              file=sys.stderr)
        return 1
    return 0
