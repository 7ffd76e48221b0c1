"""Seeded, bounded fuzzing of the bag tools (issue 14): truncations, bit flips, zeroed
ranges and damaged length fields applied to small bags; ``bag info``, ``analyze``, the
replay reading path and ``bag reindex`` run on each. No traceback, no hang (an alarm per
case), bounded memory, and reindex keeps at least what the readers read. One real player
run on a damaged bag closes it."""
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

HERE = Path(__file__).resolve().parent
SEED = 14
CASES = 60
RSS_LIMIT_MB = 600


@pytest.fixture(scope='module')
def fuzz_results(tmp_path_factory):
    work = tmp_path_factory.mktemp('fuzz')
    p = subprocess.run([sys.executable, str(HERE / 'bag_fuzz_worker.py'), str(work), str(SEED), str(CASES)],
                       capture_output=True, text=True, timeout=1800)      # each case has its own alarm
    assert p.returncode == 0, p.stderr[-3000:]
    lines = [json.loads(ln) for ln in p.stdout.splitlines() if ln.startswith('{')]
    return lines[:-1], lines[-1]['peak_rss_mb'], work


def test_every_case_ran(fuzz_results):
    cases, _, _ = fuzz_results
    assert len(cases) == CASES


def test_no_traceback_no_hang(fuzz_results):
    cases, _, _ = fuzz_results
    bad = []
    for c in cases:
        if 'timeout' in c or 'exc' in c:
            bad.append((c['case'], c.get('timeout') or c['exc'][-800:]))
            continue
        for step in ('info', 'analyze', 'reindex'):
            if c[step]['exc'] or c[step]['tb']:
                bad.append((c['case'], step, c['ops'], (c[step]['exc'] or '')[-800:]))
        if c['read']['exc']:
            bad.append((c['case'], 'read', c['ops'], c['read']['exc'][-800:]))
    assert not bad, bad


def test_exit_statuses(fuzz_results):
    cases, _, _ = fuzz_results
    for c in cases:
        assert c['info']['rc'] in (0, 1, 3), c
        assert c['analyze']['rc'] in (0, 1), c
        assert c['reindex']['rc'] in (0, 1), c
        if c['info']['rc'] == 0:
            assert c['info']['count'] == c['read']['count'], c      # a clean verdict holds


def test_reindex_keeps_at_least_what_is_read(fuzz_results):
    cases, _, _ = fuzz_results
    damaged = 0
    for c in cases:
        n_read = c['read']['count']
        n_info = c['info'].get('count', 0)
        assert c['after']['count'] >= max(n_read, n_info), c
        if c['info']['rc'] == 3:
            damaged += 1
        if c['reindex']['rc'] == 0 and c['after']['count'] > 0:
            assert c['after']['problems'] == [], c                   # the repaired bag reads clean
    assert damaged >= CASES // 3                                     # the mutations do damage


def test_memory_bounded(fuzz_results):
    """Peak memory of the worker; time is bounded by the per-case alarm (test_no_traceback_no_hang),
    not asserted (a loaded machine makes any deadline fail)."""
    cases, peak, _ = fuzz_results
    assert peak < RSS_LIMIT_MB, peak
    assert all(c['seconds'] >= 0 for c in cases)


def test_player_on_a_damaged_bag(ros_domain, tmp_path):
    """One real replay: a bag with a damaged chunk plays every readable message, warns with
    the file and byte, and exits 0 without a traceback."""
    import shutil

    from admt_ros.bag import mcapio
    from admt_ros.bag.reader import BagReader
    d = tmp_path / 'bag'
    shutil.copytree(HERE.parent / 'bags' / 'prr3_rehab_fuzzy', d)
    f = next(d.glob('*.mcap'))
    first = mcapio.open_summary(f)[1].chunks[0]
    b = bytearray(f.read_bytes())
    b[first.data_offset + 300] ^= 4
    f.write_bytes(bytes(b))
    readable = sum(1 for _ in BagReader(d).messages())
    assert readable > 0
    env = {**os.environ, 'ROS_DOMAIN_ID': str(ros_domain)}
    p = subprocess.run([sys.executable, '-m', 'admt_ros.cli', 'replay', str(d), '--fast'],
                       capture_output=True, text=True, timeout=120, env=env)
    out = p.stdout + p.stderr
    assert p.returncode == 0 and 'Traceback' not in out, out
    assert f'published {readable} messages' in out
    assert f'chunk at byte {first.offset}' in out and 'damaged parts of the bag skipped' in out
