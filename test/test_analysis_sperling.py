"""Sperling ride index: hand-computed sinusoid answers (train paper Eqs. 1-4, Tables 1-2)."""
import math

import numpy as np
import pytest

from admt_ros.analysis import sperling as sp
from admt_ros.core.params import ParameterError


def _b_quality(f):
    # Eq. 3 written out by hand, with the (1 + 3.55 f^2) denominator factor.
    num = ((1 - 0.056 * f * f) ** 2 + (0.645 * f) ** 2) * 3.55 * f * f
    den = ((1 - 0.252 * f * f) ** 2 + (1.547 * f - 0.00444 * f ** 3) ** 2) * (1 + 3.55 * f * f)
    return 1.14 * math.sqrt(num / den)


def _b_comfort(f, k):
    num = 1.911 * f * f + (0.25 * f * f) ** 2
    den = (1 - 0.277 * f * f) ** 2 + (1.563 * f - 0.0368 * f ** 3) ** 2
    return k * math.sqrt(num / den)


def test_weighting_values_by_hand():
    # f = 5 Hz: quality numerator (0.16 + 10.400625) * 88.75, denominator
    # (28.09 + 51.552...) * 89.75 -> B = 1.14 * sqrt(0.13108...) = 0.4128
    assert sp.weighting(5.0, 'vertical', 'quality') == pytest.approx(0.41280452, rel=1e-6)
    assert sp.weighting(5.0, 'lateral', 'quality') == pytest.approx(0.41280452, rel=1e-6)
    for f in (0.5, 1.0, 2.0, 7.3, 30.0):
        assert sp.weighting(f, 'vertical', 'quality') == pytest.approx(_b_quality(f), rel=1e-12)
        assert sp.weighting(f, 'vertical', 'comfort') == pytest.approx(_b_comfort(f, 0.588), rel=1e-12)
        assert sp.weighting(f, 'lateral', 'comfort') == pytest.approx(_b_comfort(f, 0.737), rel=1e-12)
    # the restored f^2 makes both curves vanish at DC (the misprinted form tends to 1.14)
    assert sp.weighting(1e-3, 'vertical', 'quality') < 0.01
    f = np.linspace(0.5, 30, 50)
    assert sp.weighting(f).shape == (50,)


@pytest.mark.parametrize('method', ['spectral', 'psd'])
@pytest.mark.parametrize('axis', ['vertical', 'lateral'])
def test_sinusoid_matches_hand_value(method, axis):
    fs, f0, A = 200.0, 4.0, 0.3          # 0.3 m/s^2 = 30 cm/s^2 peak, integer periods
    t = np.arange(int(20 * fs)) / fs
    x = A * np.sin(2 * np.pi * f0 * t) + 0.05   # offset is removed
    k = sp.COMFORT_K[axis]
    wq = (30.0 * _b_quality(f0)) ** 0.3                    # Eq. 1: (a^3 B^3)^(1/10)
    wc = (30.0 * _b_comfort(f0, k)) ** 0.3
    rel = 1e-9 if method == 'spectral' else 2e-3
    assert sp.ride_index(x, fs, axis, 'quality', method) == pytest.approx(wq, rel=rel)
    assert sp.ride_index(x, fs, axis, 'comfort', method) == pytest.approx(wc, rel=rel)


def test_two_tones_combine_as_tenth_power_sum():
    fs = 100.0
    t = np.arange(1000) / fs
    x = 0.2 * np.sin(2 * np.pi * 2 * t) + 0.1 * np.cos(2 * np.pi * 8 * t)
    w1 = (20 * _b_comfort(2, 0.588)) ** 0.3
    w2 = (10 * _b_comfort(8, 0.588)) ** 0.3
    expect = (w1 ** 10 + w2 ** 10) ** 0.1
    assert sp.ride_index(x, fs, 'vertical', 'comfort') == pytest.approx(expect, rel=1e-9)


def test_band_limits_exclude_components():
    fs = 200.0
    t = np.arange(2000) / fs
    x = 0.5 * np.sin(2 * np.pi * 40 * t)          # above 30 Hz
    assert sp.ride_index(x, fs) == pytest.approx(0.0, abs=1e-3)
    assert sp.ride_index(x, fs, band=(0.5, 50)) > 1.0


def test_psd_without_factor_two_reads_low():
    # documents the factor 2: without it the rms form is 2^-0.15 = 0.901 of Eq. 1
    fs, f0 = 200.0, 5.0
    t = np.arange(4000) / fs
    x = 0.4 * np.sin(2 * np.pi * f0 * t)
    w_sp = sp.ride_index(x, fs, method='spectral')
    w_psd = sp.ride_index(x, fs, method='psd')
    assert w_psd == pytest.approx(w_sp, rel=2e-3)
    assert (w_psd / 2 ** 0.15) / w_sp == pytest.approx(0.9013, abs=2e-3)


def test_windowed_values():
    fs = 100.0
    t = np.arange(int(23 * fs)) / fs
    amp = np.where(t < 10, 0.1, 0.4)
    x = amp * np.sin(2 * np.pi * 5 * t)
    r = sp.sperling(x, fs, 'vertical', window_s=5.0)
    assert len(r.window_t) == 4 and np.allclose(r.window_t, [0, 5, 10, 15])
    lo = (10 * _b_quality(5)) ** 0.3
    hi = (40 * _b_quality(5)) ** 0.3
    assert np.allclose(r.window_quality, [lo, lo, hi, hi], rtol=1e-9)
    assert r.window_comfort[2] > r.window_comfort[0]
    d = r.to_dict()
    assert len(d['windows']) == 4 and d['windows'][0]['quality_label'] == sp.quality_label(lo)


def test_labels_tables_1_2():
    assert sp.quality_label(0.7) == 'Very good'
    assert sp.quality_label(1.0) == 'Very good'
    assert sp.quality_label(2.5) == 'Satisfactory'
    assert sp.quality_label(4.2) == 'Not acceptable for running'
    assert sp.quality_label(4.9) == 'Dangerous'
    assert 'beyond' in sp.quality_label(6.0)
    # paper: 0.66 "just noticeable", 2.25 "more pronounced but not unpleasant"
    assert sp.comfort_label(0.66) == 'Just noticeable'
    assert sp.comfort_label(2.25) == 'More pronounced but not unpleasant'
    assert sp.comfort_label(3.1) == 'Very irregular'
    assert sp.comfort_label(3.4).startswith('Extremely irregular')
    assert sp.comfort_label(5.0).startswith('Extremely unpleasant')


def test_bad_input_names_parameter():
    with pytest.raises(ParameterError, match="'axis'"):
        sp.ride_index(np.zeros(100), 100, axis='longitudinal')
    with pytest.raises(ParameterError, match="'method'"):
        sp.ride_index(np.zeros(100), 100, method='foo')
    with pytest.raises(ParameterError, match="'acc_m_s2'"):
        sp.ride_index(np.array([0.0, np.nan] * 10), 100)
    with pytest.raises(ParameterError, match="'fs'"):
        sp.ride_index(np.zeros(100), 0)
