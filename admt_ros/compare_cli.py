"""``admt-ros compare BAG_A BAG_B [...]``: recorded runs side by side (no ROS graph).

Prints a metrics table (each run's tracking, effort, Sperling and plant-section figures, and
its ratio to the first run); ``--plots DIR`` overlays the signals the runs share with each
run's difference from the first; ``--json`` / ``--markdown`` write the table.
Exit status: 0 ok, 1 a bag cannot be read or the runs share nothing to compare, 2 bad args.
"""
from __future__ import annotations

import json
import sys
from pathlib import Path


def add_arguments(p):
    p.add_argument('bags', nargs='+', metavar='BAG', help='two or more bag directories (or .mcap files); '
                   'the first is the one the others are compared with')
    p.add_argument('--label', action='append', default=[], metavar='NAME',
                   help='a name per bag, in order (default: the bag folder names)')
    p.add_argument('--plots', metavar='DIR', help='write overlay and difference PNGs into this directory')
    p.add_argument('--json', metavar='PATH', help='write the side-by-side table as JSON')
    p.add_argument('--markdown', metavar='PATH', help='write the side-by-side table as Markdown')
    p.add_argument('--start', type=float, default=None, metavar='S', help='ignore messages stamped before S seconds')
    p.add_argument('--end', type=float, default=None, metavar='S', help='ignore messages stamped after S seconds')


def run(args) -> int:
    from .analysis import compare as cmp
    from .analysis.cli import analyze
    from .bag.writer import BagError
    from .core.params import ParameterError
    if len(args.bags) < 2:
        raise ParameterError('BAG', f'give at least two bags to compare (got {len(args.bags)})')
    if args.label and len(args.label) != len(args.bags):
        raise ParameterError('--label', f'give one per bag ({len(args.bags)}), or none (got {len(args.label)})')
    labels = args.label or cmp.default_labels(args.bags)
    reps, stores = [], []
    for b in args.bags:
        try:
            rep, store = analyze(b, t_start=args.start, t_end=args.end)
        except BagError as exc:
            print(f'admt-ros compare: error: {b}: {exc}', file=sys.stderr)
            return 1
        for p in rep['problems']:
            print(f'admt-ros compare: warning: {b}: {p}', file=sys.stderr)
        reps.append(rep)
        stores.append(store)
    table = cmp.side_by_side(labels, reps)
    shared = [r for r in table['rows'] if all(v is not None for v in r['values'])]
    print(f'compare {" vs ".join(labels)}: {len(table["rows"])} metrics, {len(shared)} in every run')
    for line in cmp.text_lines(table):
        print(line)
    files: list[str] = []
    if args.plots:
        notes: list = []
        files = cmp.plot(labels, stores, args.plots, notes)
        for n in notes:
            print(f'admt-ros compare: note: {n}', file=sys.stderr)
        print(f'{len(files)} plots in {args.plots}')
    if args.json:
        Path(args.json).parent.mkdir(parents=True, exist_ok=True)
        Path(args.json).write_text(json.dumps({'bags': list(args.bags), **table, 'plots': files}, indent=2,
                                              default=lambda o: None))
    if args.markdown:
        Path(args.markdown).parent.mkdir(parents=True, exist_ok=True)
        Path(args.markdown).write_text(cmp.markdown(table, list(args.bags), files))
    if not shared:
        print('admt-ros compare: the runs share no metric (different plants or topics?)', file=sys.stderr)
        return 1
    return 0
