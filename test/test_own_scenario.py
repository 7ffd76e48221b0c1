"""Your own scenario and controller (issue 19): docs/scenarios.md comes from the tables the loader
checks (test_docs keeps it current), `admt-ros validate` checks a file without running it, and a
controller without gains for its plant refuses to start naming them (no other plant's tuning)."""
import pytest
import yaml

from admt_ros.cli import main
from admt_ros.core import scenario as scn
from admt_ros.core.params import ParameterError

P2P = {'kind': 'point_to_point', 'params': {'target': [0.4, 0.35, 0.3, 0.25, 0.25, 0.2, 0.1, 0.1]}}


def test_the_loader_allows_exactly_the_documented_fields(tmp_path):
    names = [f.name for f in scn.SCENARIO_FIELDS]
    for table, where, data in ((scn.SCENARIO_FIELDS, None, {'plant': 'fourbar', 'gird': 1}),
                               (scn.TIME_FIELDS, 'time', {'plant': 'fourbar', 'time': {'durration': 1}}),
                               (scn.RECORD_FIELDS, 'record', {'plant': 'fourbar', 'record': {'topic': []}}),
                               (scn.COMPONENT_FIELDS, 'plant', {'plant': {'kind': 'fourbar', 'param': {}}})):
        with pytest.raises(ParameterError) as e:
            scn.parse(data, 'test')
        allowed = str(e.value).split('allowed: ')[1]
        assert allowed.split(', ') == ([f.name for f in table] if where else sorted(names)), str(e.value)
    docs = (scn.config_dir().parent / 'docs' / 'scenarios.md').read_text()
    for table in (scn.SCENARIO_FIELDS, scn.COMPONENT_FIELDS, scn.TIME_FIELDS, scn.RECORD_FIELDS):
        for f in table:
            assert f'| `{f.name}` |' in docs, f.name


def test_fuzzy_without_gains_for_the_plant_refuses_naming_them(tmp_path):
    s = scn.parse({'plant': 'continuum', 'controller': 'fuzzy', 'reference': P2P,
                   'time': {'dt': 0.001, 'duration': 0.01}}, 'test')
    with pytest.raises(ParameterError) as e:
        scn.build(s)
    msg = str(e.value)
    assert "parameter 'e_gain'" in msg and 'give e_gain, de_gain, u_gain' in msg and '\n' not in msg
    # the 3PRR keeps its tuned gains (config/fuzzy.yaml's) without a file
    _, law, _ = scn.build(scn.parse({'plant': 'prr3', 'controller': 'fuzzy', 'reference': 'rehab'}, 'test'))
    assert list(law.ku) == [400.0] * 3
    # given for the arm, they are used
    s2 = scn.parse({'plant': 'continuum', 'reference': P2P, 'controller': {'kind': 'fuzzy', 'params': {
        'e_gain': [100.0], 'de_gain': [1.0], 'u_gain': [200.0]}}}, 'test')
    assert list(scn.build(s2)[1].ku) == [200.0] * 8


def test_validate_checks_scenarios_and_studies(tmp_path, capsys):
    good = tmp_path / 'good.yaml'
    good.write_text(yaml.safe_dump({'plant': 'continuum', 'controller': {'kind': 'fuzzy', 'params': {
        'e_gain': [100.0], 'de_gain': [1.0], 'u_gain': [200.0]}}, 'reference': P2P}))
    assert main(['validate', str(good), 'train_sperling']) == 0
    out = capsys.readouterr().out.splitlines()
    assert out[0].startswith('ok: scenario good: continuum + fuzzy') and out[1].startswith('ok: study train_sperling')
    bad = tmp_path / 'bad.yaml'
    bad.write_text(yaml.safe_dump({'plant': {'kind': 'continuum', 'params': {'spring_stiffness': 'soft'}}}))
    nogain = tmp_path / 'nogain.yaml'
    nogain.write_text(yaml.safe_dump({'plant': 'continuum', 'controller': 'fuzzy', 'reference': P2P}))
    assert main(['validate', str(bad), str(nogain)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 2 and 'bad.yaml' in err[0] and 'nogain.yaml' in err[1] and 'e_gain' in err[1], err


def test_run_refuses_a_law_without_gains_before_any_node_starts(tmp_path, capsys):
    f = tmp_path / 'nogain.yaml'
    f.write_text(yaml.safe_dump({'plant': 'continuum', 'controller': 'fuzzy', 'reference': P2P}))
    assert main(['run', str(f)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "parameter 'e_gain'" in err[0] and "plant 'continuum'" in err[0], err
