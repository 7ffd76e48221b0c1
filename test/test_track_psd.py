"""FRA track irregularity generator: PSD of long samples vs the analytic Table 5 spectra."""
import numpy as np
import pytest

from admt_ros.core.params import ParameterError
from admt_ros.models import track as trk

BAND = trk.DEFAULT_BAND


@pytest.mark.parametrize('track_class', [1, 2, 3, 4, 5, 6])
def test_welch_psd_matches_fra_spectrum_across_band(track_class):
    ds = 0.25
    prof = trk.generate(track_class, length=2 ** 18 * ds, ds=ds, band=BAND, seed=11 + track_class)
    lo, hi = 2 * np.pi / BAND[1], 2 * np.pi / BAND[0]
    # 1/3-octave-like bands over the whole FRA band; every band must be within +-20 %
    edges = np.geomspace(lo, hi, 14)
    for ch in trk.CHANNELS:
        w, S = trk.welch_psd(getattr(prof, ch), ds, nperseg=2 ** 14)
        checked = 0
        for a, b in zip(edges[:-1], edges[1:]):
            m = (w >= a) & (w < b)
            if not m.any():
                continue
            ratio = S[m].mean() / trk.psd_si(ch, w[m], track_class).mean()
            assert abs(ratio - 1.0) < 0.2, (ch, track_class, a, b, ratio)
            checked += 1
        assert checked >= 12
        # and the variance is the band integral of the one-sided PSD
        var = np.var(getattr(prof, ch))
        assert var == pytest.approx(trk.band_variance(ch, track_class, BAND), rel=0.02)
        # nothing outside the band: a wavelength of 1 m (below 1.524 m) carries no power
        m_out = w > 2 * np.pi / 1.2
        assert S[m_out].mean() < 1e-3 * trk.psd_si(ch, 2 * np.pi / 1.6, track_class)


def test_psd_units_and_class_ordering():
    # class 1 is the worst, class 6 the best, in vertical and alignment
    w = np.array([0.05, 0.5, 2.0])
    for ch in ('vertical', 'alignment'):
        vals = [trk.psd(ch, w, c) for c in range(1, 7)]
        for a, b in zip(vals[:-1], vals[1:]):
            assert np.all(a >= b)
    # hand value: class 6 vertical at W = Wc: k Av Wc^2 / (Wc^2 * 2 Wc^2) = k Av / (2 Wc^2) [cm^2/(rad/m)]
    wc = 0.8245
    assert trk.psd('vertical', wc, 6) == pytest.approx(0.25 * 0.0339 / (2 * wc ** 2))
    assert trk.psd_si('vertical', wc, 6) == pytest.approx(1e-4 * 0.25 * 0.0339 / (2 * wc ** 2))


def test_seeded_and_reproducible():
    a = trk.generate(5, length=5000, ds=0.25, seed=3)
    b = trk.generate(5, length=5000, ds=0.25, seed=3)
    c = trk.generate(5, length=5000, ds=0.25, seed=4)
    assert np.array_equal(a.vertical, b.vertical) and np.array_equal(a.crosslevel, b.crosslevel)
    assert not np.allclose(a.vertical, c.vertical)
    # channels are independent streams (correlation small)
    assert abs(np.corrcoef(a.vertical, a.alignment)[0, 1]) < 0.3


def test_sample_interpolates_wraps_and_leads_in():
    p = trk.generate(4, length=4000, ds=0.25, seed=1, lead_in=50.0)
    s = np.array([100.0, 100.125, 100.0 + p.length])
    v = p.sample(s)
    j = 400
    assert v[0, 0] == pytest.approx(p.vertical[j])
    assert v[0, 1] == pytest.approx(0.5 * (p.vertical[j] + p.vertical[j + 1]))
    assert v[0, 2] == pytest.approx(v[0, 0])           # periodic
    assert np.all(p.sample(np.array([-5.0, 0.0])) == 0.0)
    assert abs(p.sample(np.array([25.0]))[0, 0]) <= abs(p.vertical[100]) * 0.51


def test_bad_inputs_are_refused():
    with pytest.raises(ParameterError, match='track_class'):
        trk.generate(7)
    with pytest.raises(ParameterError, match='wavelength_band'):
        trk.generate(5, band=(300.0, 1.0))
    with pytest.raises(ParameterError, match='wavelength_band'):
        trk.generate(5, ds=1.0, band=(1.524, 304.8))


def test_csv_profile_roundtrip(tmp_path):
    s = np.arange(0, 200.0, 0.5)
    z = 0.002 * np.sin(2 * np.pi * s / 20.0)
    f = tmp_path / 'prof.csv'
    f.write_text('s,vertical\n' + '\n'.join(f'{a},{b}' for a, b in zip(s, z)))
    p = trk.load_csv(f)
    assert p.ds == 0.5 and np.allclose(p.vertical, z) and not p.alignment.any()
    bad = tmp_path / 'bad.csv'
    bad.write_text('s,vertical\n0,0\n1,0\n3,0\n')
    with pytest.raises(ParameterError, match='uniformly'):
        trk.load_csv(bad)
