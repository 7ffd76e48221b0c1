"""Issue 21: hostile inputs, round two (hand-built MCAP files, not truncation or bit flips).

The cases are test/hostile_cases.py's (the campaign test/hostile_campaign.py runs every
tool on each in its own interpreter); here each family is checked in-process and cheaply:
what a complete reading keeps, what ``bag info`` reports, and the bounds. Seed 2121 draws
the seeded variants (which chunk, which bit, how the declared size lies)."""
import json
import os
import random
import signal
import struct
import subprocess
import sys
import textwrap
from contextlib import contextmanager
from pathlib import Path

import pytest

import hostile_cases as hc
from admt_ros.bag import mcapio
from admt_ros.bag.cdr import CdrError, Codec
from admt_ros.bag.reader import BagReader
from admt_ros.bag.writer import BagError
from admt_ros.cli import main as cli
from bounded import bounded

SEED = 2121
ROOT = Path(__file__).resolve().parents[1]


@contextmanager
def deadline(seconds=20):
    """A hang fails the test instead of the suite (SIGALRM)."""
    def boom(*_):
        raise TimeoutError(f'took more than {seconds} s')
    old = signal.signal(signal.SIGALRM, boom)
    signal.alarm(seconds)
    try:
        yield
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, old)


def _cli(args, capsys):
    with deadline():
        rc = cli(args)
    out = capsys.readouterr()
    assert 'Traceback' not in out.out + out.err
    return rc, out.out, out.err


QUICK = [n for n, (fam, _, _) in hc.CASES.items()
         if fam in ('MCAP structure', 'records inside chunks', 'compression', 'schemas',
                    'topics and channel QoS', 'metadata.yaml') and not n.startswith('record_count_bomb')
         and n not in ('meta_huge',)]


@pytest.mark.parametrize('name', QUICK)
def test_every_case_reads_completely_and_bag_info_says_what_is_wrong(name, tmp_path):
    """Each case: the reading path (convert, replay, analyze) keeps what a complete reading
    keeps, ``bag info``'s verified scan counts the same and reports a problem exactly where
    the file has one (a legal file reads clean)."""
    family, flag, build = hc.CASES[name]
    d = tmp_path / name
    with deadline():
        expect = build(d)
        r = BagReader(d)
        n_read = sum(1 for _ in r.messages())
        v = BagReader(d, verify=True)
        info = v.info()
    assert n_read >= expect, (n_read, expect, r.problems)
    assert info['message_count'] >= expect, info['problems']
    if flag is False:
        assert not info['problems'] and not r.problems, info['problems'] + r.problems
    elif flag is not None:
        assert info['problems'], f'{name}: bag info found nothing'
    if flag is True:
        assert r.problems, f'{name}: the reading path said nothing'


def _seeded_variants():
    rng = random.Random(SEED)
    out = []
    for _ in range(10):
        kind = rng.choice(['omit', 'lie', 'flip', 'loose'])
        comp = rng.choice(['zstd', 'lz4', ''])
        out.append((kind, comp, rng.randrange(3), rng.choice([-7, -1, 1, 3, 100, 0, 10 << 30]),
                    rng.randrange(1, 60)))
    return out


@pytest.mark.parametrize('kind,comp,chunk,lie,at', _seeded_variants())
def test_seeded_variants_lose_nothing_readable(kind, comp, chunk, lie, at, tmp_path):
    """Seeded (2121): a chunk the index omits, a declared size that lies under a right CRC,
    a payload bit flipped under a stale CRC, loose messages after the chunks. Every message
    is read by both paths, and the fault is said (loose messages are legal: nothing said)."""
    plan = hc.standard_plan(3, 150)
    if kind == 'loose':
        plan.append(('loose', [(2, 5000 + k) for k in range(at)]))
    data, pos = hc.indexed_bag(plan, compression='' if kind == 'flip' else (comp or 'zstd'),
                               omit_chunk=chunk if kind == 'omit' else None)
    b = bytearray(data)
    c = pos['chunks'][chunk]
    if kind == 'lie':
        v = 0 if lie == 0 else max(c['usize'] + lie, 0) if abs(lie) < 1000 else lie
        struct.pack_into('<Q', b, c['offset'] + 9 + 16, v)
    elif kind == 'flip':
        b[c['data_offset'] + c['usize'] - at % 8 - 1] ^= 1 << (at % 8)   # inside the last payload
    d = tmp_path / 'bag'
    hc.write_bag(d, bytes(b))
    n = hc.total(plan)
    with deadline():
        r = BagReader(d)
        got = sum(1 for _ in r.messages())
        v = BagReader(d, verify=True)
    assert got == n and v.message_count == n, (got, v.message_count, n, r.problems, v.problems)
    if kind == 'loose':
        assert not r.problems and not v.problems
    else:
        assert v.problems and r.problems
    if kind == 'flip':
        assert any('not verified' in p for p in v.problems)


def test_record_count_bombs_stay_under_200_mb(tmp_path):
    """8 M empty records in one 248 MiB zstd chunk (a 34 KB file) used to take 1.3 GB in
    ``bag info`` and time out in convert; 3 M in a 93 MiB chunk (under the cap) too. Both
    are refused with one problem each, peak RSS under 200 MB (2 x input + 200 MB)."""
    out, _ = bounded(f'''
        import hostile_cases as hc
        from admt_ros.bag.reader import BagReader
        from admt_ros.bag.writer import BagError
        for name in ('record_count_bomb_zstd', 'record_count_bomb_small'):
            d = {str(tmp_path)!r} + '/' + name
            hc.CASES[name][2](d)
            for verify in (True, False):
                try:
                    r = BagReader(d, verify=verify)
                    out[name + str(verify)] = [sum(1 for _ in r.messages()), r.problems]
                except BagError as exc:
                    out[name + str(verify)] = [0, [str(exc)]]
    ''', tmp_path)
    assert out['rss_mb'] < 200, out['rss_mb']
    for k in ('record_count_bomb_zstdTrue', 'record_count_bomb_zstdFalse'):
        assert 'memory cap' in out[k][1][0], out[k]
    for k in ('record_count_bomb_smallTrue', 'record_count_bomb_smallFalse'):
        assert 'message records' in out[k][1][0] and 'memory cap' in out[k][1][0], out[k]


def test_sparse_terabyte_after_a_killed_writer_is_not_scanned(tmp_path):
    """A killed writer's file extended sparse to 1 TB: the resync skips the hole (SEEK_DATA)
    and gives up after a bounded scan; used to read to the end (minutes)."""
    d = tmp_path / 'kw'
    expect = hc.CASES['killed_writer_sparse'][2](d)
    with deadline(15):
        r = BagReader(d)
        assert sum(1 for _ in r.messages()) == expect
    assert any('nothing readable after it' in p for p in r.problems), r.problems


def test_bounded_resync_gives_up_on_dense_garbage(tmp_path, monkeypatch):
    monkeypatch.setenv('ADMT_BAG_RESYNC_MAX_MB', '2')
    f = tmp_path / 'g.mcap'
    good = hc.indexed_bag(hc.standard_plan(1, 10), summary=False)[0]
    f.write_bytes(good[:-(13 + 29 + 8)] + b'\x00\x05' + bytes(8 << 20))
    with deadline():
        idx = mcapio.scan_file(f)
    assert idx.message_count == 20 and any('gave up' in p and 'ADMT_BAG_RESYNC_MAX_MB' in p for p in idx.problems)


@pytest.mark.parametrize('name', ['fifo', 'symlink_loop', 'directory_named_mcap', 'metadata_fifo'])
def test_filesystem_cases_never_block_or_traceback(name, tmp_path, capsys):
    """A FIFO named like a bag file blocked every tool in open(); a symlink loop and a
    directory named X_1.mcap gave tracebacks. Now: not opened, said, the rest read."""
    d = tmp_path / name
    expect = hc.CASES[name][2](d)
    for args in (['bag', 'info', str(d)], ['bag', 'reindex', str(d)]):
        rc, out, err = _cli(args, capsys)
        if expect:
            assert rc in (0, 3) and 'not a regular file' in out + err or 'loop' in out + err, (out, err)
        else:
            assert rc == 1 and len(err.strip().splitlines()) == 1 and 'FIFO' in err
    if expect:
        with deadline():
            assert sum(1 for _ in BagReader(d).messages()) == expect


def test_convert_reports_problems_and_checks_its_output_first(tmp_path, capsys):
    """``bag convert`` ignored the reader's problems (exit 0 on cut files); output paths
    that are a file or under one gave a traceback after the reading."""
    d = tmp_path / 'src'
    hc.CASES['stale_crc_bit_flip'][2](d)
    rc, out, _ = _cli(['bag', 'convert', str(d), str(tmp_path / 'copy')], capsys)
    assert rc == 3 and 'problem:' in out and 'not verified' in out
    rc, out, _ = _cli(['bag', 'convert', str(ROOT / 'bags' / 'fourbar_clearance'), str(tmp_path / 'ok')], capsys)
    assert rc == 0 and 'problem:' not in out
    f = tmp_path / 'a_file'
    f.write_text('x')
    for dst in (f, f / 'under'):
        rc, out, err = _cli(['bag', 'convert', str(d), str(dst)], capsys)
        assert rc == 2 and len(err.strip().splitlines()) == 1 and str(f) in err
    rc, out, err = _cli(['analyze', str(ROOT / 'bags' / 'fourbar_clearance'), '--json', str(f / 'r.json')], capsys)
    assert rc == 2 and '--json' in err and len(err.strip().splitlines()) == 1


def test_bag_info_says_incomplete_against_metadata(tmp_path, capsys):
    d = tmp_path / 'm'
    hc.CASES['meta_wrong_counts'][2](d)
    rc, out, _ = _cli(['bag', 'info', str(d)], capsys)
    assert rc == 3 and 'incomplete: metadata.yaml lists 1500' in out and 'verified: every chunk' not in out


def test_schema_fan_out_and_a_field_named_self():
    """Types F_i holding two F_(i+1) made the decoder generator inline 2^40 fields (analyze
    ran past 60 s); a legal field named ``self`` raised "multiple values for argument"."""
    txt = 'x/F1 a\nx/F1 b\n' + ''.join(hc.DELIM + f'MSG: x/F{i}\nx/F{i + 1} a\nx/F{i + 1} b\n'
                                       for i in range(1, 40)) + hc.DELIM + 'MSG: x/F40\nfloat64 z\n'
    with deadline(5), pytest.raises(CdrError, match='fan-out'):
        Codec('x/msg/F0', txt).decoder()
    c = Codec('x/msg/S', 'float64 self\nint32 _type_\n')
    payload = c.encode({'self': 2.5, '_type_': 3})
    assert c.interpret(payload).self == 2.5 and c.decode(payload).self == 2.5


def test_deep_yaml_in_qos_and_metadata_is_one_problem(tmp_path):
    for name in ('qos_nested_brackets', 'qos_deep_block', 'meta_deep', 'meta_alias_bomb', 'meta_huge'):
        d = tmp_path / name
        expect = hc.CASES[name][2](d)
        with deadline(20):
            r = BagReader(d)
        assert r.message_count == expect
        assert any(('nests' in p or 'values' in p or 'not valid YAML' in p) for p in r.problems), (name, r.problems)


def test_missing_bag_and_file_kinds_are_one_line(tmp_path):
    os.mkfifo(tmp_path / 'p.mcap')
    with deadline(5), pytest.raises(BagError, match='FIFO'):
        BagReader(tmp_path / 'p.mcap')
    with pytest.raises(BagError, match='does not exist'):
        BagReader(tmp_path / 'nope')


# --------------------------------------------------------------------------- scenario, params, study files (item 12)
SCN = (ROOT / 'config' / 'scenarios' / 'continuum_circle_smbsc.yaml').read_text().replace(
    'params_file: continuum.yaml', f'params_file: {ROOT}/config/continuum.yaml').replace(
    'params_file: smbsc.yaml', f'params_file: {ROOT}/config/smbsc.yaml')


def _bomb(levels=9):
    return '\n'.join(['x0: &a0 [1, 1, 1, 1, 1, 1, 1, 1, 1]'] + [
        f'x{i}: &a{i} [' + ', '.join([f'*a{i - 1}'] * 9) + ']' for i in range(1, levels)]) + '\n'


YAML_CASES = {
    # name: (file text (bytes), what the one-line error says)
    'anchor_bomb_in_plant_params': (_bomb() + SCN.replace('  params:\n', '  params:\n    bomb: *a8\n'), 'alias'),
    'extra_3000_deep_flow': (SCN + 'extra: ' + '[' * 3000 + ']' * 3000 + '\n', 'nest'),
    'extra_3000_deep_block': (SCN + 'extra:\n' + ''.join('  ' * (i + 1) + f'k{i}:\n' for i in range(3000)), 'nests deeper'),
    'array_of_2M': (SCN + 'extra:\n  a: [' + ','.join(['1'] * 2_000_000) + ']\n', 'more than 100000 values'),
    'real_time_factor_1e-300': (SCN.replace('time: {mode: lockstep', 'time: {real_time_factor: 1.0e-300, mode: realtime'),
                                'real_time_factor'),
    'non_utf8': (SCN.encode() + b'extra: {a: "\xff"}\n', 'not UTF-8'),
}


@pytest.mark.parametrize('name', list(YAML_CASES))
def test_hostile_scenario_files_are_one_line_errors(name, tmp_path):
    """An anchor bomb in plant.params hung the run (817 MB at 90 s in params.flatten);
    extra: 3000-20000 deep gave RecursionError; a 2 M-element array took over 90 s;
    real_time_factor 1e-300 was accepted (harness timeout 1e298 s)."""
    from admt_ros.core import scenario as scn
    from admt_ros.core.params import ParameterError
    text, why = YAML_CASES[name]
    f = tmp_path / 's.yaml'
    f.write_bytes(text if isinstance(text, bytes) else text.encode())
    with deadline(20), pytest.raises(ParameterError) as e:
        scn.load(f)
    assert why in str(e.value) and '\n' not in str(e.value)


def test_params_file_anchor_bomb_and_ros_floats(tmp_path):
    """A ros__parameters anchor bomb hung flatten; ``gravity: 1e1`` (a double for rcl's
    parser) was read as a string and refused."""
    from admt_ros.core import scenario as scn
    from admt_ros.core.params import ParameterError, load_params_yaml
    f = tmp_path / 'p.yaml'
    f.write_text(_bomb() + '/**:\n  ros__parameters:\n    gains: *a8\n')
    with deadline(20), pytest.raises(ParameterError, match='alias'):
        load_params_yaml(f)
    f.write_text('/**:\n  ros__parameters:\n    gravity: 1e1\n    k: !!python/tuple [1, 2]\n    name: 1e1x\n')
    assert load_params_yaml(f) == {'gravity': 10.0, 'k': [1, 2], 'name': '1e1x'}
    g = tmp_path / 'g.yaml'
    g.write_text(SCN.replace('    initial_position', '    gravity: 1e1\n    initial_position'))
    assert scn.load(g).plant.params['gravity'] == 10.0


@pytest.mark.parametrize('text', [b'grid: {a: "\xff"}\n', ('grid: ' + '[' * 20000 + ']' * 20000).encode(),
                                  ('grid:\n' + ''.join(' ' * (i + 1) + f'k{i}:\n' for i in range(300))).encode(),
                                  (_bomb() + 'grid: {a: *a8}\n').encode()])
def test_hostile_study_files_are_one_line_errors(text, tmp_path):
    """Study files that tracebacked: non-UTF-8, 20000-deep nesting (and an anchor bomb)."""
    from admt_ros.sweep.base import StudyError
    from admt_ros.sweep.study import load
    f = tmp_path / 'st.yaml'
    f.write_bytes(text)
    with deadline(20), pytest.raises(StudyError) as e:
        load(f)
    assert '\n' not in str(e.value)


# --------------------------------------------------------------------------- sweep study files (item 13)
def _study(**kw):
    d = {'function': 'admt_ros.reproduce.train:sperling_cell', 'grid': {'product': {'speed': [10.0, 20.0, 30.0]}},
         'metrics': ['a']}
    d.update(kw)
    return d


@pytest.mark.parametrize('fn', ['os:system', 'subprocess:run', 'admt_ros.sweep.base:os.system',
                                'admt_ros.sweep.base:load_callable'])
def test_study_function_must_be_a_registered_target(fn):
    """``function: os:system`` with ``cells: [{command: ...}]`` ran a shell command: a study
    file was arbitrary code and nothing said so. Now refused before any import, unless
    --allow-code."""
    from admt_ros.sweep.base import StudyError
    from admt_ros.sweep.study import check_function, parse
    with pytest.raises(StudyError, match='allow-code'):
        parse(_study(function=fn, grid={'cells': [{'command': 'touch /tmp/admt21_pwned'}]}), 'x')
    check_function(fn, allow_code=True)                  # the escape hatch
    parse(_study(metrics=['samples']), 'x')              # the shipped target passes
    assert not os.path.exists('/tmp/admt21_pwned')


@pytest.mark.parametrize('grid,why', [
    ({'product': {'speed': {'linspace': [0, 1, 1e9]}}}, 'linspace num'),
    ({'product': {'speed': {'arange': [0, 1e12, 1]}}}, 'arange'),
    ({'product': {'speed': {'linspace': [0, 1, 10000]}, 'track_class': {'linspace': [1, 6, 10000]}}}, '10000 x 10000'),
    ({'product': {'speed': {'linspace': [0, 1, 1e300]}}}, 'linspace num'),
    ({'product': {'speed': {'arange': [0, float('inf'), 1]}}}, 'finite'),
])
def test_study_grids_are_capped(grid, why):
    """linspace num 1e9 / arange [0, 1e12, 1] tracebacked (MemoryError); a 10^4 x 10^4 grid
    reached 3.9 GB in 60 s. Refused in one line before anything is allocated."""
    from admt_ros.sweep.base import StudyError
    from admt_ros.sweep.study import parse
    with deadline(10), pytest.raises(StudyError, match=why) as e:
        parse(_study(grid=grid), 'x', resolve=False)
    assert '\n' not in str(e.value)


def _store(d):
    from admt_ros.sweep.results import ResultStore
    from admt_ros.sweep.study import parse
    st = parse(_study(), 'x', resolve=False)
    logs = []
    return st, ResultStore(d, st, logs.append), logs


def _fill(d, n=3):
    st, s, _ = _store(d)
    s.open()
    for c in st.cells()[:n]:
        s.append(c, {'metrics': {'a': float(c.index)}, 'status': 'ok'})
    s.write_meta(st.cells())
    s.close()
    return st


@pytest.mark.parametrize('damage', ['non_utf8', 'field_128k', 'zero_bytes', 'no_header', 'garbage_row'])
def test_results_csv_resumes_from_damage_with_one_line_each(damage, tmp_path):
    """results.csv with a non-UTF-8 byte or a 128 KiB field tracebacked on resume; a 0-byte
    file got rows appended without a header and the next resume refused the folder."""
    d = tmp_path / 'out'
    st = _fill(d)
    f = d / 'results.csv'
    lines = f.read_bytes().splitlines(keepends=True)
    if damage == 'non_utf8':
        lines[2] = lines[2].replace(b'ok', b'o\xff')
    elif damage == 'field_128k':
        lines[2] = lines[2].rstrip(b'\n') + b'x' * (128 << 10) + b'\n'
    elif damage == 'zero_bytes':
        lines = []
    elif damage == 'no_header':
        lines = lines[1:]
    else:
        lines.insert(2, b'\x00garbage,"unclosed\n')
    f.write_bytes(b''.join(lines))
    st2, s, logs = _store(d)
    with deadline(10):
        s.open()
    todo = [c for c in st2.cells() if not s.finished(c.id)]
    for c in todo:
        s.append(c, {'metrics': {'a': 1.0}, 'status': 'ok'})
    s.close()
    st3, s3, logs3 = _store(d)
    s3.open(write=False)                                    # the next resume reads it clean
    assert all(s3.finished(c.id) for c in st3.cells()) and not logs3, logs3
    if damage not in ('zero_bytes', 'field_128k'):      # a long field is valid CSV: read, nothing to say
        assert logs and all('\n' not in m for m in logs), logs
    assert len(todo) == {'non_utf8': 1, 'field_128k': 0, 'zero_bytes': 3, 'no_header': 0, 'garbage_row': 0}[damage]


def test_results_folder_of_the_wrong_kind_and_disk_full(tmp_path, monkeypatch):
    """results.csv as a directory tracebacked; disk full on --out tracebacked and left
    study.json.tmp. Now one line each, nothing left behind, the file cut to whole rows."""
    from admt_ros.sweep.base import StudyError
    d = tmp_path / 'out'
    _fill(d)
    (d / 'results.csv').unlink()
    (d / 'results.csv').mkdir()
    st, s, _ = _store(d)
    with pytest.raises(StudyError, match='not a regular file'):
        s.open()
    os.rmdir(d / 'results.csv')
    (d / 'study.json').unlink()
    st, s, _ = _store(d)
    s.open()
    real = os.fsync

    def full(fd):
        raise OSError(28, 'No space left on device')
    monkeypatch.setattr(os, 'fsync', full)
    with pytest.raises(StudyError, match='No space left on device') as e:
        s.write_meta(st.cells())
    assert '\n' not in str(e.value) and not list(d.glob('*.tmp'))
    before = (d / 'results.csv').read_bytes()
    with pytest.raises(StudyError, match='No space left'):
        s.append(st.cells()[0], {'metrics': {'a': 1.0}, 'status': 'ok'})
    monkeypatch.setattr(os, 'fsync', real)
    s.close()
    assert (d / 'results.csv').read_bytes() == before


def _gone(pid: int) -> bool:
    try:
        with open(f'/proc/{pid}/stat') as fh:
            return fh.read().rsplit(')', 1)[1].split()[0] == 'Z'   # a zombie has exited
    except (FileNotFoundError, ProcessLookupError):     # reaped before the open, or between it and the read
        return True


def test_sigkilled_sweep_leaves_no_orphans(tmp_path):
    """After SIGKILL of a sweep, the resource tracker, the forkserver and both pool workers
    (330 MB) stayed: each worker blocks on a queue whose write end it holds. Now each worker
    watches the sweep's pid (pidfd) and exits with it; the forkserver and the tracker then end
    through their own pipes."""
    script = tmp_path / 'sweep_kill.py'
    script.write_text(textwrap.dedent('''
        import json, os, time
        from admt_ros.sweep.engine import LocalEngine
        if __name__ == '__main__':
            e = LocalEngine(2)
            e.start()
            kids = open(f'/proc/{os.getpid()}/task/{os.getpid()}/children').read().split()
            print(json.dumps({'workers': [int(w['worker'].rsplit(':', 1)[1]) for w in e.worker_info],
                              'children': [int(k) for k in kids]}), flush=True)
            for _ in e.run(time.sleep, [60] * 4):
                pass
    '''))
    p = subprocess.Popen([sys.executable, str(script)], stdout=subprocess.PIPE, text=True, cwd=ROOT,
                         env={**os.environ, 'PYTHONPATH': str(ROOT)})
    try:
        info = json.loads(p.stdout.readline())
        pids = info['workers'] + info['children']
        assert len(info['workers']) == 2 and len(pids) >= 4, info
        import time
        time.sleep(0.5)                                   # the cells are running
        p.kill()
        p.wait(10)
        end = time.monotonic() + 30
        while time.monotonic() < end and not all(_gone(q) for q in pids):
            time.sleep(0.1)
        left = [q for q in pids if not _gone(q)]
    finally:
        p.kill()
    for q in left:                                        # do not leave them to the next test
        try:
            os.kill(q, signal.SIGKILL)
        except ProcessLookupError:
            pass
    assert not left, f'orphans after SIGKILL: {left}'


# --------------------------------------------------------------------------- live graph (items 2, 11)
def test_stray_commands_are_counted_not_decoded_into_the_signals():
    """A node publishing JointState{name: ['x']} on <ns>/effort_command made the harness die
    with a KeyError in signals_from_messages; one copying the joint names drove the signals.
    Only the bound controller's commands (its frame_id, known names) make the signals."""
    from types import SimpleNamespace as S
    from admt_ros.core import graph as g, scenario as scn
    from admt_ros.harness import foreign_commands, signals_from_messages
    spec = g.build(scn.load('continuum_circle_smbsc'))
    nq, names = len(spec.joint_names), list(spec.command_names)
    js = [(k, S(name=list(spec.joint_names), position=[0.0] * nq, velocity=[0.0] * nq, effort=[0.0] * nq))
          for k in range(3)]
    own = [(k, S(name=names, effort=[1.0] * len(names), header=S(frame_id=spec.controller.fqn))) for k in range(3)]
    stray = [(0, S(name=['x'], effort=[5.0], header=S(frame_id='/x'))),
             (1, S(name=names, effort=[9.0] * len(names), header=S(frame_id='/stray'))),
             (2, S(name=names[:2], effort=[1.0], header=S(frame_id=spec.controller.fqn)))]
    m = {f'{spec.ns}/joint_states': js, f'{spec.ns}/effort_command': stray + own}
    r = signals_from_messages(spec, m)
    assert (r.u == 1.0).all() and foreign_commands(spec, m) == 3


def _run_beside(domain, frame_id, tmp_path, capfd, node_name, **mimic):
    """`admt-ros run continuum_circle_smbsc` (in-process) with a CommandMimic on its domain."""
    from admt_ros.core import graph as g, scenario as scn
    spec = g.build(scn.load('continuum_circle_smbsc'))
    with hc.CommandMimic(domain, spec.ns, spec.command_names, frame_id, node_name=node_name, **mimic) as m:
        with deadline(300):
            rc = cli(['run', 'continuum_circle_smbsc', '--mode', 'inprocess', '--domain-id', str(domain),
                      '--duration', '4', '--json', str(tmp_path / 'run.json')])
    out = capfd.readouterr()
    assert 'Traceback' not in out.out + out.err
    return rc, out.err, json.loads((tmp_path / 'run.json').read_text()), m, spec


def test_a_node_impersonating_the_controller_is_refused(ros_domain, tmp_path, capfd):
    """A node that copies the bound controller's frame_id and answers the states (seeded: which
    of them, with what effort) drove the plant: its duplicates were counted 'stale' and the run
    exited 0. The plant now stops on the first command under that name that the controller
    never sends, with one ERROR line naming the impersonator and its GID as the graph lists
    it; `admt-ros run` exits 7 with that line."""
    import random
    rng = random.Random(SEED)
    every, effort = rng.choice([1, 2, 3]), rng.uniform(20.0, 80.0)
    rc, err, summary, m, spec = _run_beside(ros_domain, '/continuum/smbsc_controller', tmp_path, capfd,
                                            'imposter', every=every, effort=effort)
    assert m.sent > 0 and m.gid is not None
    assert rc == 7, err[-2000:]
    line = [ln for ln in err.splitlines() if ln.startswith('admt-ros run: error: ')]
    assert len(line) == 1, err[-2000:]
    assert line[0].startswith('admt-ros run: error: impersonated controller: ')
    # the impersonator by its GID, and by name where the graph has its node's name by then (at
    # t = 0.001 s it may not: an endpoint is listed before its node's discovery info arrives;
    # that made this test fail once, 2026-12-24). The summary, later, names it.
    named = f'/imposter (GID {m.gid})' in line[0]
    unnamed = f'a node the graph does not name yet (GID {m.gid})' in line[0]
    assert (named or unnamed) and '/continuum/smbsc_controller (GID ' in line[0], \
        f'mimic GID {m.gid}; the line: {line[0]}'
    assert '_NODE_NAME_UNKNOWN_' not in line[0], line[0]
    assert '1 effort_command(s) under the name of the bound controller' in line[0], line[0]
    plant_err = [ln for ln in err.splitlines() if '[ERROR]' in ln and 'impersonated controller' in ln]
    assert len(plant_err) == 1                       # the plant's own ERROR line, once
    assert summary['plant_error'].startswith('impersonated controller:')
    assert '/imposter' in summary['stray_publishers']


def test_a_stray_in_its_own_name_is_counted_not_refused(ros_domain, tmp_path, capfd):
    """The same node in a name of its own stays a stray: counted foreign, warned, the run
    completes with exit 0 (no false refusal)."""
    rc, err, summary, m, spec = _run_beside(ros_domain, '/stray', tmp_path, capfd, 'stray')
    assert m.sent > 0 and m.gid is not None
    assert rc == 0, err[-2000:]
    assert 'impersonated' not in err
    assert summary['foreign_commands'] > 0 and '/stray' in summary['stray_publishers']
    assert f'another publisher on /continuum/effort_command: /stray (GID {m.gid})' in err
    assert summary['plant_error'] is None
