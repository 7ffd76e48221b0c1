"""``admt-ros bag info DIR`` / ``reindex DIR`` / ``convert SRC DST`` (pure Python, no ROS graph).

``info`` reads every chunk of every file and checks its CRC (the counts are what was read);
``--fast`` takes the counts from the files' summaries instead and says "unverified".
Exit status: 0 clean, 3 problems found (counts are what is readable), 1 unreadable or a
refused bag (one line), 2 bad arguments. ``convert`` exits 3 when the source had problems
(listed; what they name is not in the copy).
"""
from __future__ import annotations

import json
import sys


def add_arguments(p):
    sub = p.add_subparsers(dest='bag_command', required=True)
    i = sub.add_parser('info', help='topics, counts, duration, problems of a bag')
    i.add_argument('bag', help='bag directory or .mcap file')
    i.add_argument('--json', action='store_true', help='print JSON')
    i.add_argument('--fast', action='store_true',
                   help="counts from the files' summaries, chunks not read (reported as unverified)")
    r = sub.add_parser('reindex', help='repair a bag after a crash: rebuild summaries and metadata.yaml')
    r.add_argument('bag', help='bag directory')
    r.add_argument('--no-backup', action='store_true', help='do not keep damaged originals (*.mcap.damaged)')
    c = sub.add_parser('convert', help='copy a bag with another compression / a topic subset')
    c.add_argument('bag', help='source bag')
    c.add_argument('output', help='new bag directory')
    c.add_argument('--compression', choices=['none', 'zstd', 'lz4'], default='zstd',
                   help='chunk compression of the copy (default zstd)')
    c.add_argument('--topic', action='append', default=None, help='keep only these topics (repeatable)')
    c.add_argument('--exclude', default=None, metavar='REGEX', help='drop topics matching this regex')


def run(args) -> int:
    from ..core.params import ParameterError
    from .reader import BagReader
    from .reindex import reindex
    from .writer import BagError
    try:
        if args.bag_command == 'info':
            r = BagReader(args.bag, verify=not args.fast)
            info = r.info(sim_time=not args.fast)
            rc = 3 if info['problems'] else 0
            if args.json:
                print(json.dumps(info, indent=2))
                return rc
            print(f'bag:          {info["path"]}')
            print(f'files:        {", ".join(info["files"])}'
                  + ('' if info['has_metadata_yaml'] else '  (no metadata.yaml)'))
            if info['verified'] and not info['problems']:
                how = '(verified: every chunk read and CRC-checked)'
            elif info['verified']:
                how = '(every chunk read and CRC-checked: what is readable; problems below)'
            else:
                how = (f'(unverified: from the summaries of {", ".join(info["unverified_files"])}; '
                       'run without --fast to check)')
            if info['incomplete']:
                how += f'; incomplete: metadata.yaml lists {info["metadata_message_count"]}'
            print(f'messages:     {info["message_count"]}  {how}')
            print(f'duration:     {info["duration_s"]:.3f} s (receive time)')
            if info.get('publish_time_start_s') is not None:
                print(f'message time: {info["publish_time_start_s"]:.6f} .. {info["publish_time_end_s"]:.6f} s '
                      '(header stamps: simulation time)')
            w = max((len(t) for t in info['topics']), default=5)
            for t, d in info['topics'].items():
                print(f'  {t:<{w}}  {d["count"]:>8}  {d["type"]}')
            for p in info['problems']:
                print(f'problem: {p}')
            return rc
        if args.bag_command == 'convert':
            from .convert import convert
            out = convert(args.bag, args.output, args.compression, args.topic, args.exclude)
            for p in out['problems']:
                print(f'problem: {p}')
            print(f'wrote {args.output}: {out["messages"]} messages on {len(out["topics"])} topics'
                  + (f'; {len(out["problems"])} problems in the source (above): what they name is not in '
                     'the copy' if out['problems'] else ''))
            return 3 if out['problems'] else 0
        out = reindex(args.bag, keep_damaged=not args.no_backup)
        for p in out['problems']:
            print(f'found: {p}')
        print(f'reindexed {out["directory"]}: {out["message_count"]} messages, '
              f'repaired {", ".join(out["repaired"]) or "nothing"}; metadata.yaml written')
        return 0
    except BagError as exc:
        print(f'admt-ros bag: error: {exc}', file=sys.stderr)
        return 1
    except ParameterError as exc:
        print(f'admt-ros bag: error: {exc}', file=sys.stderr)
        return 2
