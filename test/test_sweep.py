"""`admt-ros sweep` (issue 10): study files, engines (local, Dask LocalCluster), resume,
failing cells, one-line errors, seeds, plots. Cells are short train runs (2 s records)."""
import csv
import json

import pytest
import yaml

from admt_ros.cli import main
from admt_ros.sweep import study as st
from admt_ros.sweep.engine import DaskEngine, LocalEngine, map_cells
from admt_ros.sweep.results import read_csv
from admt_ros.sweep.run import run_study
from admt_ros.reproduce import train as rt

TRAIN = {
    'study': 'small_train',
    'function': 'admt_ros.reproduce.train:sperling_cell',
    'params': {'duration': 2.0},
    'grid': {'product': {'vehicle': ['passenger'], 'track_class': [4, 6], 'speed': [20.0, 40.0]}},
    'metrics': ['vertical_ride_comfort', 'lateral_ride_quality'],
}


def write(tmp_path, data, name='s.yaml'):
    p = tmp_path / name
    p.write_text(yaml.safe_dump(data, sort_keys=False))
    return p


def metric_table(out):
    _, rows = read_csv(out / 'results.csv')
    return {r['cell']: (r['status'], r['vertical_ride_comfort'], r['lateral_ride_quality']) for r in rows}


def test_local_run_resume_and_values(tmp_path):
    s = st.parse(TRAIN, 'test')
    out = tmp_path / 'out'
    first = run_study(s, out, LocalEngine(1), progress=False)
    assert (first.total, first.computed, first.ok, first.exit_status) == (4, 4, 4, 0)
    rows = read_csv(out / 'results.csv')[1]
    assert len(rows) == 4
    # each row is the reproduction's cell (same function, same numbers)
    r = next(x for x in rows if x['track_class'] == 6 and x['speed'] == 40.0)
    direct = rt.run_cell('passenger', 6, 40.0, duration=2.0)
    assert r['vertical_ride_comfort'] == direct['vertical_ride_comfort']
    assert r['lateral_ride_quality'] == direct['lateral_ride_quality']
    assert r['status'] == 'ok' and r['wall_s'] > 0 and r['cpu_s'] > 0 and r['worker']
    # the same study again computes nothing
    again = run_study(st.parse(TRAIN, 'test'), out, LocalEngine(1), progress=False)
    assert (again.computed, again.skipped) == (0, 4)
    assert len(read_csv(out / 'results.csv')[1]) == 4
    meta = json.loads((out / 'study.json').read_text())
    assert meta['last_run']['computed'] == 0 and len(meta['runs']) == 2
    assert {c['cell'] for c in meta['cells']} == {x['cell'] for x in rows}
    assert meta['versions']['numpy'] and meta['definition']['function'] == TRAIN['function']
    # a crash in the middle of writing a row: that cell (only) runs again
    text = (out / 'results.csv').read_text()
    (out / 'results.csv').write_text(text[:-20])
    third = run_study(st.parse(TRAIN, 'test'), out, LocalEngine(1), progress=False)
    assert (third.computed, third.skipped) == (1, 3)
    assert metric_table(out) == {x['cell']: (x['status'], x['vertical_ride_comfort'], x['lateral_ride_quality'])
                                 for x in rows}
    # a grown grid computes only the new cells; a changed definition is refused in one line
    grown = dict(TRAIN, grid={'product': {'vehicle': ['passenger'], 'track_class': [4, 6], 'speed': [20.0, 40.0, 60.0]}})
    g = run_study(st.parse(grown, 'test'), out, LocalEngine(1), progress=False)
    assert (g.computed, g.skipped) == (2, 4)
    changed = dict(TRAIN, params={'duration': 3.0})
    with pytest.raises(st.StudyError) as e:
        run_study(st.parse(changed, 'test'), out, LocalEngine(1), progress=False)
    assert 'argument --out:' in str(e.value) and 'changed: params' in str(e.value) and '\n' not in str(e.value)


def test_local_pool_and_dask_localcluster_give_identical_results(tmp_path):
    distributed = pytest.importorskip('distributed')
    s = st.parse(TRAIN, 'test')
    with LocalEngine(2, warm_up=rt.WARM_UP) as eng:
        a = run_study(s, tmp_path / 'local', eng, progress=False)
    assert a.ok == 4
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, host='127.0.0.1',
                                  dashboard_address=None) as cluster:
        with DaskEngine(cluster=cluster, warm_up=rt.WARM_UP) as eng:
            b = run_study(st.parse(TRAIN, 'test'), tmp_path / 'dask', eng, progress=False)
            assert eng.workers == 2 and not eng.version_mismatch
    assert b.ok == 4 and b.engine.startswith('dask, 2 workers')
    ta, tb = metric_table(tmp_path / 'local'), metric_table(tmp_path / 'dask')
    assert ta == tb and len(ta) == 4
    workers = {r['worker'] for r in read_csv(tmp_path / 'dask' / 'results.csv')[1]}
    assert workers and all(':' in w for w in workers)


def test_failing_cell_is_recorded_and_the_study_goes_on(tmp_path, capsys):
    # 0.2 m wavelengths at 80 m/s are above the Nyquist frequency of 2 ms: the model refuses that cell
    data = dict(TRAIN, grid=[{'product': {'vehicle': ['passenger'], 'track_class': [6], 'speed': [20.0, 80.0]}}],
                params={'duration': 2.0, 'wavelength_band': [0.2, 304.8], 'track_ds': 0.05})
    out = tmp_path / 'out'
    rc = main(['sweep', str(write(tmp_path, data)), '--out', str(out), '--workers', '1', '--no-progress'])
    assert rc == 101                       # 100 + one failed cell
    rows = read_csv(out / 'results.csv')[1]
    bad = [r for r in rows if r['status'] == 'failed']
    good = [r for r in rows if r['status'] == 'ok']
    assert len(bad) == 1 and len(good) == 1 and bad[0]['speed'] == 80.0
    assert 'Nyquist' in bad[0]['error'] and '\n' not in bad[0]['error'] and bad[0]['vertical_ride_comfort'] is None
    assert isinstance(good[0]['vertical_ride_comfort'], float)
    err = capsys.readouterr()
    assert 'failed cell 1 (vehicle=passenger, track_class=6, speed=80.0)' in err.err
    assert '1 failed' in err.out
    # failed cells count as finished; --retry-failed runs them again
    assert main(['sweep', str(write(tmp_path, data)), '--out', str(out), '--workers', '1', '--no-progress']) == 101
    assert json.loads((out / 'study.json').read_text())['last_run']['computed'] == 0
    assert main(['sweep', str(write(tmp_path, data)), '--out', str(out), '--workers', '1', '--no-progress',
                 '--retry-failed']) == 101
    assert json.loads((out / 'study.json').read_text())['last_run']['computed'] == 1


BAD = [
    ({'grid': {'product': {'vehicle': ['passenger'], 'spead': [20.0]}}}, "'spead'", 'unknown parameter'),
    ({'grid': {'product': {'speed': []}}}, "'grid.product'", 'empty'),
    ({'grid': []}, "'grid'", 'empty'),
    ({'metrics': ['vertical_ride_comfort', 'ride_comfort_vertical']}, "'metrics'",
     "unknown metric 'ride_comfort_vertical'"),
    ({'metrics': 3}, "'metrics'", 'list of names'),
    ({'grid': {'product': {'speed': 20.0}}}, "'grid.product'", 'must be a list'),
    ({'grid': {'product': {'speed': ['fast']}}}, "'speed'", 'must be a number'),
    ({'grid': {'product': {'speed': [-5.0]}}}, "'speed'", '> 0'),
    ({'grid': {'zip': {'speed': [10.0, 20.0], 'track_class': [4]}}}, "'grid.zip'", 'unequal length'),
    ({'params': [1, 2]}, "'params'", 'must be a mapping'),
    ({'seed': {'base': -1}}, "'seed.base'", 'integer >= 0'),
    ({'seed': {'param': 'speed'}}, "'seed.param'", 'also swept'),
    ({'function': 'admt_ros.reproduce.train:no_such_cell'}, "'function'", 'cannot import'),
    ({'function': None, 'scenario': None}, "'scenario'", 'exactly one of'),
    ({'gird': {}}, "'gird'", 'unknown field'),
    ({'plots': {'x': 'colour'}}, "'plots.x'", 'must be a swept parameter'),
]


@pytest.mark.parametrize('change,field,text', BAD)
def test_bad_study_files_get_one_line_errors(tmp_path, capsys, change, field, text):
    data = dict(TRAIN, **change)
    rc = main(['sweep', str(write(tmp_path, data)), '--out', str(tmp_path / 'out'), '--no-progress'])
    err = capsys.readouterr().err.strip()
    assert rc == 2
    assert err.count('\n') == 0, err
    assert f'study field {field}' in err and text in err, err
    assert not (tmp_path / 'out').exists()            # nothing ran


def test_scenario_study_metrics_from_the_analysis_report(tmp_path):
    from admt_ros.analysis.report import build_report
    from admt_ros.analysis.tracking import SeriesStore
    from admt_ros.core import scenario as scn
    from admt_ros.sweep.cells import flatten_report
    data = {'scenario': 'train_passenger', 'params': {'time.duration': 2.5},
            'grid': {'product': {'plant.speed': [20.0, 40.0]}},
            'metrics': ['sperling.imu_centre.vertical.ride_comfort', 'samples']}
    s = st.parse(data, 'test')
    assert s.label('plant.speed') == 'plant.speed [m/s]'
    r = run_study(s, tmp_path / 'out', LocalEngine(1), progress=False)
    assert r.ok == 2
    rows = {x['plant.speed']: x for x in read_csv(tmp_path / 'out' / 'results.csv')[1]}
    sc = scn.load('train_passenger').with_overrides(duration=2.5)
    sc.plant.params['speed'] = 40.0
    plant, _, _ = scn.build(sc)
    res = scn.run_batch(sc)
    outs = plant.outputs(0.0, plant.initial_state())
    rep = build_report(SeriesStore.from_simresult(res, sc.namespace, {k: tuple(o.labels) for k, o in outs.items()},
                                                  {k: o.kind for k, o in outs.items()}))
    flat = flatten_report(rep, sc.namespace)
    assert rows[40.0]['sperling.imu_centre.vertical.ride_comfort'] == flat['sperling.imu_centre.vertical.ride_comfort']
    assert rows[40.0]['samples'] == len(res.t) == 1251
    assert rows[20.0]['sperling.imu_centre.vertical.ride_comfort'] != rows[40.0]['sperling.imu_centre.vertical.ride_comfort']
    # a metric the report does not have: one line naming it and the available ones
    with pytest.raises(st.StudyError) as e:
        st.parse(dict(data, metrics=['sperling.imu_middle.vertical.ride_comfort']), 'test')
    msg = str(e.value)
    assert "unknown metric 'sperling.imu_middle.vertical.ride_comfort'" in msg
    assert 'sperling.imu_centre.vertical.ride_comfort' in msg and '\n' not in msg
    with pytest.raises(st.StudyError, match="'controller.k1'.*has no controller"):
        st.parse(dict(data, grid={'product': {'controller.k1': [1.0]}}), 'test')
    with pytest.raises(st.StudyError, match=r"'plant.sped'.*unknown parameter of plant 'train'"):
        st.parse(dict(data, grid={'product': {'plant.sped': [1.0]}}), 'test')


def test_seeds_are_derived_from_the_named_parameters_and_reach_the_model(tmp_path):
    data = dict(TRAIN, seed={'param': 'track_seed', 'from': ['track_class'], 'base': 7})
    s = st.parse(data, 'test')
    cells = s.cells()
    by = {(c.values['track_class'], c.values['speed']): c for c in cells}
    assert by[(4, 20.0)].seed == by[(4, 40.0)].seed != by[(6, 20.0)].seed
    assert by[(4, 20.0)].seed == st.cell_seed({'track_class': 4}, 7)
    assert st.cell_seed({'speed': 10}) == st.cell_seed({'speed': 10.0})       # 10 and 10.0: the same cell
    run_study(s, tmp_path / 'out', LocalEngine(1), progress=False)
    rows = read_csv(tmp_path / 'out' / 'results.csv')[1]
    r = next(x for x in rows if x['track_class'] == 6 and x['speed'] == 20.0)
    assert r['track_seed'] == r['seed'] == by[(6, 20.0)].seed
    direct = rt.run_cell('passenger', 6, 20.0, duration=2.0, seed=r['seed'])
    assert r['vertical_ride_comfort'] == direct['vertical_ride_comfort']
    assert r['vertical_ride_comfort'] != rt.run_cell('passenger', 6, 20.0, duration=2.0, seed=0)['vertical_ride_comfort']


def test_dry_run_and_plots(tmp_path, capsys):
    p = write(tmp_path, TRAIN)
    assert main(['sweep', str(p), '--dry-run', '--workers', '2']) == 0
    out = capsys.readouterr().out
    assert 'study small_train: 4 cells, 0 finished, 4 to run; one cell (vehicle=passenger, track_class=4, speed=20.0)' in out
    assert 'on 2 workers' in out
    assert main(['sweep', str(p), '--out', str(tmp_path / 'o'), '--workers', '1', '--plots', '--no-progress']) == 0
    pngs = sorted(x.name for x in (tmp_path / 'o' / 'plots').glob('*.png'))
    assert pngs == ['lateral_ride_quality.png', 'vertical_ride_comfort.png']
    assert main(['sweep', str(p), '--dry-run', '--out', str(tmp_path / 'o')]) == 0
    assert '4 cells, 4 finished, 0 to run' in capsys.readouterr().out


def test_status_lines_without_a_terminal(tmp_path, capsys):
    main(['sweep', str(write(tmp_path, TRAIN)), '--out', str(tmp_path / 'o'), '--workers', '1', '--status-every', '2'])
    lines = [x for x in capsys.readouterr().err.splitlines() if x.startswith('study small_train:')]
    assert [x.split(',')[0] for x in lines] == ['study small_train: 2/4 cells', 'study small_train: 4/4 cells']


def _square(x):
    if x == 3:
        raise ValueError('three')
    return x * x


def test_map_cells_keeps_order_and_raises():
    assert map_cells(abs, [-3, 2, -1], workers=2, progress=False) == [3, 2, 1]
    with pytest.raises(ValueError, match='three'):
        map_cells(_square, [1, 2, 3], workers=1, progress=False)


def test_shipped_studies_parse():
    from admt_ros.core.scenario import config_dir
    names = {p.stem for p in (config_dir() / 'studies').glob('*.yaml')}
    assert {'train_sperling', 'fourbar_speed_bifurcation', 'fourbar_stiffness_bifurcation',
            'continuum_smbsc_gains'} <= names
    tr = st.load('train_sperling')
    assert len(tr.cells()) == 64
    assert {c.values['vehicle'] for c in tr.cells()} == {'passenger', 'freight'}
    assert len(st.load('fourbar_speed_bifurcation').cells()) == 32
    assert len(st.load('fourbar_stiffness_bifurcation').cells()) == 16
    assert len(st.load('continuum_smbsc_gains').cells()) == 27


def test_results_csv_is_plain_csv(tmp_path):
    run_study(st.parse(TRAIN, 'test'), tmp_path / 'o', LocalEngine(1), progress=False)
    with open(tmp_path / 'o' / 'results.csv', newline='') as fh:
        rows = list(csv.DictReader(fh))
    assert list(rows[0]) == ['cell', 'vehicle', 'track_class', 'speed', 'seed', 'vertical_ride_comfort',
                             'lateral_ride_quality', 'status', 'error', 'wall_s', 'cpu_s', 'worker']
    assert all(float(r['vertical_ride_comfort']) > 0 for r in rows)


def test_per_worker_caches_give_the_computed_result():
    from admt_ros.core import memo
    memo.clear_all()
    with memo.enabled(False):
        cold = rt.run_cell('freight', 5, 15.0, duration=2.0)
    rt.run_cell('freight', 5, 25.0, duration=2.0)             # fills the caches (another speed)
    h0 = memo.stats()
    warm = rt.run_cell('freight', 5, 15.0, duration=2.0)      # track and discretisation reused
    h1 = memo.stats()
    assert h1['train_track']['hits'] == h0['train_track']['hits'] + 1
    assert h1['train_discretisation']['hits'] == h0['train_discretisation']['hits'] + 1
    for k in ('vertical_ride_comfort', 'lateral_ride_quality', 'positions'):
        assert warm[k] == cold[k]
    # another model (creep wheelsets: other matrices and contact arrays) misses the discretisation cache
    rt.run_cell('freight', 5, 15.0, duration=2.0, wheelset_model='creep')
    assert memo.stats()['train_discretisation']['misses'] == h1['train_discretisation']['misses'] + 1
