"""Bad input anywhere a user types it gets one line naming the field and the allowed values.

Scenario files, ROS params files (batch path and node start-up), track CSV files, and the CLI's
scenario names, help and listing.
"""
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from admt_ros.core import scenario as scn
from admt_ros.core.params import ParameterError, load_params_yaml
from admt_ros.models import track

BIN = Path(sys.executable).parent
BASE = 'plant: {kind: fourbar, params: {configuration: ideal, wait_for_command: false}}\n'

# (scenario text, the field the one-line error must name)
SCENARIOS = [
    (BASE + 'time: {dt: .inf, duration: 0.1}', 'time.dt'),
    (BASE + 'time: {dt: abc, duration: 0.1}', 'time.dt'),
    (BASE + 'time: {dt: 0.5, duration: 0.1}', 'time.dt'),
    (BASE + 'time: {duration: .nan}', 'time.duration'),
    (BASE + 'time: {duration: true}', 'time.duration'),
    (BASE + 'time: {real_time_factor: fast}', 'time.real_time_factor'),
    (BASE + 'time: {mode: 5}', 'time.mode'),
    (BASE + 'time: {step: 1}', 'time.step'),
    (BASE + 'time: [1]', 'time'),
    (BASE + 'record: {topics: 5}', 'record.topics'),
    (BASE + 'record: {topics: ["/ok", "/9bad"]}', 'record.topics'),
    (BASE + 'record: [a]', 'record'),
    (BASE + 'record: {topic: [a]}', 'record.topic'),
    ('plant: {kind: fourbar, params: [1, 2]}', 'plant.params'),
    ('plant: {kind: fourbar, params_file: 5}', 'plant.params_file'),
    ('plant: {kind: 5}', 'plant.kind'),
    ('plant: {kind: nosuch}', 'plant'),
    ('plant: {kind: continuum}\ncontroller: {kind: smbsc, params: k1}', 'controller.params'),
    ('plant: {kind: continuum}\ncontroller: {kind: smbsc, model: [1]}', 'controller.model'),
    ('plant: {kind: continuum}\ncontroller: {kind: smbsc, gains: 1}', 'controller.gains'),
    (BASE + 'namespace: "/foo bar"', 'namespace'),
    (BASE + 'namespace: /1st', 'namespace'),
    (BASE + 'namespace: 5', 'namespace'),
    (BASE + 'extra: [1]', 'extra'),
    (BASE + 'description: [1]', 'description'),
    (BASE + 'speed: 3', 'speed'),
    ('- 1\n- 2', 'scenario'),
    ('plant: [unclosed', 'scenario'),
    ('/**/fourbar_plant:\n  ros__parameters: {configuration: ideal}', 'scenario'),   # a params file
]


@pytest.mark.parametrize('text,field', SCENARIOS, ids=[f for _, f in SCENARIOS])
def test_bad_scenario_field_is_one_line_naming_it(tmp_path, text, field):
    f = tmp_path / 'bad.yaml'
    f.write_text(text + '\n')
    with pytest.raises(ParameterError) as e:
        s = scn.load(str(f))
        scn.build(s)
    msg = str(e.value)
    assert '\n' not in msg
    assert e.value.name == field, msg


def test_good_scenario_still_loads(tmp_path):
    f = tmp_path / 'ok.yaml'
    f.write_text(BASE + 'namespace: /my_ns/fb\ntime: {dt: 0.001, duration: 0.01}\nrecord: {topics: [/my_ns/fb/joint_states]}\n')
    s = scn.load(str(f))
    assert (s.namespace, s.dt, s.record_topics) == ('/my_ns/fb', 0.001, ['/my_ns/fb/joint_states'])


PARAMS_FILES = {
    'malformed': ('/**/fourbar_plant:\n  ros__parameters: {a: [1,\n', 'not valid YAML'),
    'no_ros_parameters': ('/**/fourbar_plant:\n  configuration: ideal\n', 'has no ros__parameters'),
    'ros_parameters_list': ('/**/fourbar_plant:\n  ros__parameters: [1, 2]\n', 'must be a mapping'),
    'top_level_list': ('- 1\n', 'expected a mapping of node names'),
}


@pytest.mark.parametrize('case', sorted(PARAMS_FILES))
def test_bad_params_file_batch_path(tmp_path, case):
    text, reason = PARAMS_FILES[case]
    f = tmp_path / 'p.yaml'
    f.write_text(text)
    with pytest.raises(ParameterError) as e:
        load_params_yaml(f, 'fourbar_plant')
    assert e.value.name == 'params_file' and reason in str(e.value) and '\n' not in str(e.value)
    s = tmp_path / 's.yaml'
    s.write_text(f'plant: {{kind: fourbar, params_file: {f}}}\n')
    with pytest.raises(ParameterError, match=reason):
        scn.build(scn.load(str(s)))


def test_missing_params_file_batch_path(tmp_path):
    with pytest.raises(ParameterError, match='file not found'):
        load_params_yaml(tmp_path / 'nosuch.yaml')


@pytest.mark.parametrize('case', sorted(PARAMS_FILES) + ['missing'])
def test_bad_params_file_node_start_is_one_line_exit_2(tmp_path, case, ros_domain):
    """The node refuses the file before rcl does (rcl's error would be a traceback)."""
    f = tmp_path / 'p.yaml'
    if case != 'missing':
        f.write_text(PARAMS_FILES[case][0])
    env = dict(os.environ, ROS_DOMAIN_ID=str(ros_domain), ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST')
    r = subprocess.run([str(BIN / 'fourbar_plant'), '--ros-args', '--params-file', str(f)],
                       capture_output=True, text=True, env=env, timeout=60)
    assert r.returncode == 2, r.stdout + r.stderr
    err = [ln for ln in r.stderr.splitlines() if ln.strip()]
    assert len(err) == 1 and err[0].startswith("fourbar_plant: error: parameter 'params_file'"), r.stderr
    assert 'Traceback' not in r.stdout + r.stderr


def test_bad_ros_args_override_is_one_line_exit_2(ros_domain):
    env = dict(os.environ, ROS_DOMAIN_ID=str(ros_domain), ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST')
    r = subprocess.run([str(BIN / 'fourbar_plant'), '--ros-args', '-p', 'duration:=[1,'],
                       capture_output=True, text=True, env=env, timeout=60)
    assert r.returncode == 2 and 'Traceback' not in r.stderr, r.stderr
    assert "fourbar_plant: error: parameter 'ros-args'" in r.stderr


CSV = {
    'blank_row': ('s,vertical\n0,0\n0.25,0.001\n\n0.5,0.002\n', 'line 4 is blank'),
    'short_row': ('s,vertical\n0,0\n0.25\n0.5,0.002\n', 'line 3 has 1 values'),
    'long_row': ('s,vertical\n0,0\n0.25,0.001,7\n0.5,0.002\n', 'line 3 has 3 values'),
    'not_numeric': ('s,vertical\n0,0\n0.25,abc\n0.5,0.002\n', 'line 3 is not numeric'),
    'unknown_column': ('s,vertical,lateral\n0,0,0\n0.25,0,0\n0.5,0,0\n', 'header columns'),
    'duplicate_column': ('s,vertical,vertical\n0,0,0\n0.25,0,0\n0.5,0,0\n', 'header columns'),
    'too_short': ('s,vertical\n0,0\n', 'at least 2 rows'),
    'no_s': ('x,vertical\n0,0\n1,0\n2,0\n', 'header must contain s'),
    'non_uniform': ('s,vertical\n0,0\n1,0\n3,0\n', 'uniformly increasing'),
}


@pytest.mark.parametrize('case', sorted(CSV))
def test_bad_track_csv_is_one_line(tmp_path, case):
    text, reason = CSV[case]
    f = tmp_path / 't.csv'
    f.write_text(text)
    with pytest.raises(ParameterError, match=reason) as e:
        track.load_csv(f)
    assert e.value.name == 'profile_csv' and '\n' not in str(e.value)


def test_non_utf8_track_csv_is_one_line(tmp_path):
    f = tmp_path / 't.csv'
    f.write_bytes(b's,vertical\n0,0\n0.25,0.001\n0.5,\xff\xfe\n')
    with pytest.raises(ParameterError, match='not UTF-8'):
        track.load_csv(f)


def test_track_csv_trailing_blank_lines_are_fine(tmp_path):
    f = tmp_path / 't.csv'
    f.write_text('s,vertical\n0,0\n0.25,0.001\n0.5,0.002\n\n\n')
    assert len(track.load_csv(f).vertical) == 3


# --------------------------------------------------------------------------- CLI
def _cli(*args):
    return subprocess.run([str(BIN / 'admt-ros'), *args], capture_output=True, text=True, timeout=120)


def test_unknown_scenario_lists_the_closest_names():
    r = _cli('run', 'continuum_circl')
    assert r.returncode == 2 and 'Traceback' not in r.stderr
    assert 'continuum_circle_smbsc' in r.stderr and 'admt-ros list' in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1


def test_a_params_file_given_as_scenario_is_explained():
    r = _cli('run', str(scn.config_dir() / 'fourbar.yaml'))
    assert r.returncode == 2 and 'is a ROS params file' in r.stderr


def test_list_prints_every_scenario_with_its_description():
    r = _cli('list', '--json')
    assert r.returncode == 0, r.stderr
    items = json.loads(r.stdout)
    assert [i['name'] for i in items] == scn.list_scenarios()
    for i in items:
        assert i['description'] and i['plant'] in ('continuum', 'prr3', 'fourbar', 'train')
    text = _cli('list', 'fourbar')
    assert text.returncode == 0 and 'fourbar_clearance_compliant' in text.stdout and 'continuum' not in text.stdout


def _walk(parser, path, out):
    import argparse
    for a in parser._actions:
        if isinstance(a, argparse._SubParsersAction):
            helped = {c.dest for c in a._choices_actions}
            for name, sub in a.choices.items():
                if name not in helped:
                    out.append(f'{" ".join(path)} {name}: sub-command without help')
                _walk(sub, path + [name], out)
        elif not isinstance(a, argparse._HelpAction) and not a.help:
            out.append(f'{" ".join(path)} {"/".join(a.option_strings) or a.dest}: no help text')


def test_every_subcommand_and_option_has_help():
    from admt_ros.cli import COMMANDS, build_parser
    ap = build_parser()
    missing = []
    _walk(ap, ['admt-ros'], missing)
    assert not missing, missing
    top = ap.format_help()
    for name in list(COMMANDS) + ['reproduce']:
        assert name in ap.epilog and f'    {name}' in top, name


def test_single_process_is_mode_inprocess():
    """`admt-ros run --single-process` (issue 23): the nodes in one process and one EventsExecutor."""
    from admt_ros.cli import build_parser
    args = build_parser().parse_args(['run', 'continuum_circle_smbsc', '--single-process'])
    assert args.mode == 'inprocess'
    assert build_parser().parse_args(['run', 'continuum_circle_smbsc']).mode == 'subprocess'
