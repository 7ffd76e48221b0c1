"""Every command's output says what it found (issue 19): a summary table per analysis section
(the four-bar's included) with or without --quiet, no "section written" when nothing was
written, and `run`'s human summary beside the full --json record."""
import json
from pathlib import Path

from admt_ros.cli import main

BAGS = Path(__file__).resolve().parents[1] / 'bags'


def test_analyze_without_flags_prints_the_fourbar_table_and_writes_nothing(capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert main(['analyze', str(BAGS / 'fourbar_clearance')]) == 0
    out = capsys.readouterr().out
    assert 'section written' not in out
    assert 'fourbar:' in out and 'impacts' in out and 'max contact force [N]' in out, out
    assert 'nothing written' in out and not list(tmp_path.iterdir())


def test_analyze_quiet_prints_the_summary_tables_only(capsys, tmp_path):
    js = tmp_path / 'r.json'
    assert main(['analyze', str(BAGS / 'continuum_circle_smbsc'), '--quiet', '--json', str(js)]) == 0
    out = capsys.readouterr().out
    rep = json.loads(js.read_text())
    assert out.startswith('tracking') and 'effort' in out and 'written' not in out
    mse = next(e['mse'] for e in rep['tracking'] if e['signal'] == '|e|')
    assert f'{mse:.4g}' in out        # the table's figure is the report's


def test_run_prints_a_short_human_summary_and_keeps_the_record_for_json(capfd, tmp_path, ros_domain):
    js = tmp_path / 'run.json'
    assert main(['run', 'continuum_circle_fl', '--duration', '0.01', '--mode', 'inprocess', '--compare-batch',
                 '--domain-id', str(ros_domain), '--json', str(js)]) == 0
    out = capfd.readouterr().out
    head = out.split('messages per topic')[0].splitlines()
    assert head[0].startswith('ran continuum_circle_fl: continuum + fl, reference circle; lockstep')
    assert any(x.startswith('tracking end_effector: mean |e|^2 = ') for x in head), out
    assert any(x.startswith('batch path: max |q_graph - q_batch| = 0,') for x in head), out
    assert any(x.startswith('real time: ') for x in head), out
    assert 'None' not in out.split('messages per topic')[0] and "{'" not in out, out   # no raw reprs
    assert len(head) <= 8
    rec = json.loads(js.read_text())
    assert rec['max_abs_diff_vs_batch']['q'] == 0 and {'late_steps', 'returncodes', 'topics'} <= set(rec)


def test_train_tables_say_paper_in_brackets_only_where_there_are_brackets():
    from admt_ros.reproduce.train import markdown
    keys = ('vertical_ride_comfort', 'vertical_ride_quality', 'lateral_ride_comfort', 'lateral_ride_quality')
    cells = [dict(train='freight', track_class=c, speed_m_s=v, **{k: 2.0 for k in keys}) for c in (5, 6) for v in (5.0, 30.0)]
    text = markdown(cells, [])
    blocks = text.split('\n**')[1:]
    assert len(blocks) == 4
    for b in blocks:
        assert ('paper in brackets' in b) == ('(' in b.split('\n', 1)[1]), b


def test_run_json_dash_writes_the_record_to_standard_output_and_the_summary_to_standard_error(capfd, tmp_path,
                                                                                             ros_domain, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert main(['run', 'continuum_circle_fl', '--duration', '0.01', '--mode', 'inprocess',
                 '--domain-id', str(ros_domain), '--json', '-']) == 0
    cap = capfd.readouterr()
    rec = json.loads(cap.out)                     # standard output holds the JSON and nothing else
    assert rec['scenario'] == 'continuum_circle_fl' and rec['samples'] == 11
    assert any(x.startswith('ran continuum_circle_fl: ') for x in cap.err.splitlines()) and 'messages per topic' in cap.err
    assert not (tmp_path / '-').exists()
