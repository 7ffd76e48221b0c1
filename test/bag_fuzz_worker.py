"""Worker of test_bag_fuzz.py: mutate bags and run the bag tools on them, one case at a time.

    python test/bag_fuzz_worker.py WORKDIR SEED N_CASES

Prints one JSON line per case: what each tool returned, the message counts, any exception
(with its traceback) and the case's wall time; then one line with the peak RSS. Each case
runs under an alarm (CASE_TIMEOUT_S): a hang is reported as a TimeoutError, not waited out.
"""
from __future__ import annotations

import contextlib
import io
import json
import resource
import shutil
import signal
import struct
import sys
import time
import traceback
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
# a hang, not a slow case: a case takes well under a second on an idle machine; the bound is
# generous so that a loaded one never trips it (the per-case seconds are printed, not asserted)
CASE_TIMEOUT_S = 120
LENGTHS = [0, 1, 7, 21, 2**31 - 1, 2**32 + 5, 2**63 - 1, 2**64 - 1]


def peak_rss_mb() -> float:
    """Peak RSS of this process image (VmHWM; ru_maxrss would include the memory of the
    process that forked us, which Linux carries across exec)."""
    try:
        for line in open('/proc/self/status'):
            if line.startswith('VmHWM:'):
                return int(line.split()[1]) / 1024
    except OSError:
        pass
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


def base_bags(work: Path) -> list[Path]:
    """Small bags: the four-bar sample as shipped (zstd, one chunk) and the first 0.3 s of
    the 3PRR sample with zstd, lz4 and no compression in 4-8 KiB chunks (many chunks)."""
    from admt_ros.bag.reader import BagReader
    from admt_ros.bag.writer import BagWriter
    out = [ROOT / 'bags' / 'fourbar_clearance']
    src = BagReader(ROOT / 'bags' / 'prr3_rehab_fuzzy')
    lo, _ = src.time_range()
    for comp, chunk in (('zstd', 8192), ('lz4', 4096), ('none', 4096)):
        d = work / f'base_{comp}'
        if not d.exists():
            w = BagWriter(d, compression=comp, chunk_size=chunk, flush_period=1e9)
            for n, t in src.topics.items():
                w.add_topic(n, t.type, t.offered_qos_profiles or None, definition=t.schema or None,
                            type_hash=t.type_description_hash)
            for m in src.messages(end_ns=lo + 300_000_000):
                w.write(m.topic, m.data, m.log_time, m.publish_time)
            w.close()
        out.append(d)
    return out


def records(data: bytes):
    """Top-level record offsets of a pristine file (the mutation targets)."""
    offs, pos = [], 8
    while pos + 9 <= len(data):
        op, ln = struct.unpack_from('<BQ', data, pos)
        offs.append((pos, op))
        pos += 9 + ln
    return offs


def mutate(data: bytes, rng) -> tuple[bytes, list]:
    b = bytearray(data)
    recs = records(data)
    ops = []
    for _ in range(int(rng.integers(1, 4))):
        kind = rng.choice(['truncate', 'flip', 'zero', 'length', 'chunk_field'])
        if kind == 'truncate':
            n = int(rng.integers(0, len(b)))
            del b[n:]
            ops.append(('truncate', n))
            recs = [r for r in recs if r[0] + 9 <= n]
        elif kind == 'flip' and b:
            for _ in range(int(rng.integers(1, 9))):
                i = int(rng.integers(0, len(b)))
                bit = int(rng.integers(0, 8))
                b[i] ^= 1 << bit
                ops.append(('flip', i, bit))
        elif kind == 'zero' and b:
            i = int(rng.integers(0, len(b)))
            n = int(rng.integers(1, 4097))
            b[i:i + n] = bytes(len(b[i:i + n]))
            ops.append(('zero', i, n))
        elif kind == 'length' and recs:
            off, op = recs[int(rng.integers(0, len(recs)))]
            v = LENGTHS[int(rng.integers(0, len(LENGTHS)))] if rng.random() < 0.7 else int(rng.integers(0, 2**32))
            struct.pack_into('<Q', b, off + 1, v)
            ops.append(('length', off, op, v))
        elif kind == 'chunk_field':
            chunks = [o for o, op in recs if op == 0x06]
            if chunks:
                off = chunks[int(rng.integers(0, len(chunks)))]
                field, fmt, at = [('usize', '<Q', 25), ('crc', '<I', 33), ('complen', '<I', 37),
                                  ('start', '<Q', 9)][int(rng.integers(0, 4))]
                v = LENGTHS[int(rng.integers(0, len(LENGTHS)))] % (2**32 if fmt == '<I' else 2**64)
                if off + at + struct.calcsize(fmt) <= len(b):
                    struct.pack_into(fmt, b, off + at, v)
                    ops.append(('chunk_field', off, field, v))
    return bytes(b), ops


def call(args):
    """admt-ros main in-process: (exit status, stdout, stderr, exception or None)."""
    from admt_ros.cli import main
    out, err = io.StringIO(), io.StringIO()
    exc = None
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            rc = main(args)
        except SystemExit as e:
            rc = e.code if isinstance(e.code, int) else 2
        except TimeoutError:
            raise
        except BaseException:                      # noqa: BLE001 - reported to the test
            rc, exc = None, traceback.format_exc()
    return rc, out.getvalue(), err.getvalue(), exc


def run_case(base: Path, work: Path, rng) -> dict:
    from admt_ros.bag.reader import BagReader
    from admt_ros.bag.writer import BagError
    d = work / 'case'
    shutil.rmtree(d, ignore_errors=True)
    shutil.copytree(base, d)
    f = next(d.glob('*.mcap'))
    data, ops = mutate(f.read_bytes(), rng)
    f.write_bytes(data)
    res = {'base': base.name, 'ops': ops}
    rc, out, err, exc = call(['bag', 'info', '--json', str(d)])
    res['info'] = {'rc': rc, 'exc': exc, 'tb': 'Traceback' in out + err}
    if rc in (0, 3):
        res['info']['count'] = json.loads(out)['message_count']
    rc, out, err, exc = call(['analyze', str(d), '--quiet'])
    res['analyze'] = {'rc': rc, 'exc': exc, 'tb': 'Traceback' in out + err}
    # what analyze and replay read: BagReader (summary path when intact), decoded and raw
    try:
        r = BagReader(d)
        n = 0
        lo, _ = r.time_range()
        for m in r.messages(start_ns=lo):              # the player's loop, without publishing
            bytes(m.data)
            n += 1
        sum(1 for _ in BagReader(d).decoded())
        res['read'] = {'count': n, 'exc': None}
    except BagError as e:
        res['read'] = {'count': 0, 'exc': None, 'error': str(e)}
    except TimeoutError:
        raise
    except BaseException:                          # noqa: BLE001
        res['read'] = {'count': 0, 'exc': traceback.format_exc()}
    rc, out, err, exc = call(['bag', 'reindex', '--no-backup', str(d)])
    res['reindex'] = {'rc': rc, 'exc': exc, 'tb': 'Traceback' in out + err}
    try:
        r2 = BagReader(d, verify=True)
        res['after'] = {'count': r2.message_count, 'problems': r2.problems}
    except BagError as e:
        res['after'] = {'count': 0, 'problems': [str(e)]}
    return res


def main():
    work, seed, n = Path(sys.argv[1]), int(sys.argv[2]), int(sys.argv[3])
    bases = base_bags(work)
    rng = np.random.default_rng(seed)

    def alarm(signum, frame):
        raise TimeoutError(f'case took more than {CASE_TIMEOUT_S} s')
    signal.signal(signal.SIGALRM, alarm)
    for k in range(n):
        base = bases[k % len(bases)]
        t0 = time.monotonic()
        rss0 = peak_rss_mb()
        signal.alarm(CASE_TIMEOUT_S)
        try:
            res = run_case(base, work, rng)
        except TimeoutError as exc:
            res = {'base': base.name, 'timeout': str(exc)}
        except BaseException:                      # noqa: BLE001
            res = {'base': base.name, 'exc': traceback.format_exc()}
        finally:
            signal.alarm(0)
        res['case'] = k
        res['seconds'] = round(time.monotonic() - t0, 3)
        res['rss_growth_mb'] = peak_rss_mb() - rss0
        print(json.dumps(res), flush=True)
    print(json.dumps({'peak_rss_mb': peak_rss_mb()}), flush=True)


if __name__ == '__main__':
    main()
