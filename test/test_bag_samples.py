"""The sample bags shipped in bags/ open cleanly and analyse (README examples)."""
from pathlib import Path

import pytest

from admt_ros.analysis.cli import analyze
from admt_ros.bag.reader import BagReader

BAGS = Path(__file__).resolve().parents[1] / 'bags'
NAMES = sorted(p.name for p in BAGS.iterdir() if (p / 'metadata.yaml').exists())


def test_samples_present_and_small():
    assert {'continuum_circle_smbsc', 'continuum_circle_fl', 'train_passenger'} <= set(NAMES)
    total = sum(f.stat().st_size for f in BAGS.rglob('*') if f.is_file())
    assert total < 5e6


@pytest.mark.parametrize('name', NAMES)
def test_sample_bag_reads_and_analyses(name):
    r = BagReader(BAGS / name)
    assert not r.problems
    assert r.metadata['message_count'] == r.message_count > 0
    assert r.metadata['version'] == 9
    rep, _ = analyze(BAGS / name)
    assert not rep['problems']
    if name.startswith('continuum') or name.startswith('prr3'):
        assert any(e['signal'] == '*' and e['mse'] > 0 for e in rep['tracking'])
    if name.startswith('train'):
        axes = {(e['topic'], e['axis']) for e in rep['sperling']}
        assert ('/train/imu_centre', 'vertical') in axes and ('/train/imu_centre', 'lateral') in axes
        assert all(0 < e['ride_comfort'] < 10 for e in rep['sperling'])
