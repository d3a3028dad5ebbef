"""Filters: Tustin discretisation, steady-state start, chunk invariance, settling time."""
import math

import numpy as np
import pytest
from scipy import signal

from sea_diagnostics.core.filters import (RateTrackingFilter, SosFilter, butter_lowpass_sos,
                                          differentiator_sos, first_order_lowpass_sos,
                                          settling_time_s, tustin_sos)

FS = 1000.0


def freq_response(sos, f_hz):
    _, h = signal.sosfreqz(sos, worN=[f_hz], fs=FS)
    return h[0]


def test_butterworth_is_3db_at_cutoff_and_unity_at_dc():
    sos = butter_lowpass_sos(5.0, FS)
    assert abs(freq_response(sos, 0.0)) == pytest.approx(1.0, rel=1e-12)
    assert abs(freq_response(sos, 5.0)) == pytest.approx(1.0 / math.sqrt(2.0), rel=1e-9)


def test_tustin_matches_continuous_response_at_the_warped_frequency():
    # Tustin maps the continuous frequency w_a = 2 fs tan(w_d / (2 fs)) onto the discrete w_d:
    # H_d(e^{j w_d T}) = H(j w_a) exactly.
    j, b, k = 0.175, 1.02, 5729.6
    sos = tustin_sos([k], [j, b, k], FS)
    for f in (1.0, 20.0, 30.0, 200.0):
        wd = 2 * math.pi * f
        wa = 2 * FS * math.tan(wd / (2 * FS))
        expected = k / (j * (1j * wa) ** 2 + b * (1j * wa) + k)
        assert freq_response(sos, f) == pytest.approx(expected, rel=1e-9)


def test_differentiator_is_derivative_times_lowpass():
    d = differentiator_sos(100.0, FS)
    lp = first_order_lowpass_sos(100.0, FS)
    for f in (0.5, 10.0, 100.0):
        # Tustin of s is 2 fs (z - 1) / (z + 1) = j 2 fs tan(w T / 2).
        z = np.exp(1j * 2 * math.pi * f / FS)
        s_tustin = 2 * FS * (z - 1) / (z + 1)
        assert freq_response(d, f) == pytest.approx(s_tustin * freq_response(lp, f), rel=1e-9)
    assert abs(freq_response(d, 0.0)) < 1e-12


@pytest.mark.parametrize("x0", [0.0, 1.2, -37.5, 1e4])
def test_steady_state_start_has_no_transient(x0):
    # H_l has zero DC gain and a high-frequency gain K_SEA: a step into a filter at rest would
    # give K_SEA * x0 at the first sample.
    j, b, k = 0.175, 1.02, 5729.6
    for sos, dc in ((tustin_sos([k * j, k * b, 0.0], [j, b, k], FS), 0.0),
                    (tustin_sos([7.35 * k], [j, b, k], FS), 7.35),
                    (butter_lowpass_sos(5.0, FS), 1.0)):
        y = SosFilter(sos).process(np.full(2000, x0))
        assert np.max(np.abs(y - dc * x0)) <= 1e-9 * max(1.0, abs(x0))


def test_chunked_filtering_equals_one_pass():
    rng = np.random.default_rng(7)
    x = rng.standard_normal(5000).cumsum()
    sos = tustin_sos([5729.6 * 0.175, 5729.6 * 1.02, 0.0], [0.175, 1.02, 5729.6], FS)
    whole = SosFilter(sos).process(x)
    f = SosFilter(sos)
    cuts = np.sort(rng.choice(np.arange(1, x.size), size=60, replace=False))
    parts = [f.process(p) for p in np.split(x, cuts)]
    np.testing.assert_allclose(np.concatenate(parts), whole, rtol=1e-12, atol=1e-12)
    g = SosFilter(sos)
    single = np.array([g.process(x[i:i + 1])[0] for i in range(x.size)])
    np.testing.assert_allclose(single, whole, rtol=1e-12, atol=1e-12)


def test_reset_restarts_in_steady_state():
    f = SosFilter(butter_lowpass_sos(5.0, FS))
    f.process(np.zeros(10))
    f.restart()
    assert f.process(np.array([3.0]))[0] == pytest.approx(3.0, rel=1e-12)
    assert f.process(np.zeros(0)).size == 0


def test_settling_time_of_a_second_order_section():
    # Poles of J s^2 + B s + K decay as exp(-B t / (2 J)); Tustin keeps |z| = |(1 + sT/2) /
    # (1 - sT/2)|, close to exp(sT) for |sT| << 1. Envelope to 1e-3: t = ln(1e3) 2J / B.
    j, b, k = 0.175, 1.02, 5729.6
    sos = tustin_sos([k], [j, b, k], FS)
    assert settling_time_s(sos, FS) == pytest.approx(math.log(1e3) * 2 * j / b, rel=0.01)
    # Butterworth 5 Hz: poles at 2 pi 5 (-cos 45° +- j sin 45°): t = ln(1e3) / (2 pi 5 cos 45°).
    assert settling_time_s(butter_lowpass_sos(5.0, FS), FS) == pytest.approx(
        math.log(1e3) / (2 * math.pi * 5.0 * math.cos(math.pi / 4)), rel=0.01)


def test_settling_time_refuses_unstable_filter():
    with pytest.raises(ValueError, match=r"filter is not stable: pole radius 1\.5"):
        settling_time_s(np.array([[1.0, 0.0, 0.0, 1.0, -1.5, 0.0]]), FS)
    assert settling_time_s(np.array([[1.0, 0.0, 0.0, 1.0, 0.0, 0.0]]), FS) == 0.0


# -- RateTrackingFilter ---------------------------------------------------------------------

def _resonance():
    # The joint's spring and inertia: K / (J s^2 + B s + K), 28.8 Hz, damping ratio 0.016.
    return [5729.58], [0.175375, 1.0205, 5729.58]


def test_rate_tracking_filter_at_a_constant_rate_is_the_tustin_filter_at_that_rate():
    num, den = _resonance()
    x = np.random.default_rng(3).standard_normal(3000)
    for scale in (1.0, 0.98, 1.02):
        y = RateTrackingFilter(num, den, 1000.0).process(x, scale)
        ref = SosFilter(tustin_sos(num, den, 1000.0 * scale))(x)
        np.testing.assert_allclose(y, ref, rtol=0, atol=1e-9 * np.abs(ref).max())


def test_rate_tracking_filter_chunks_and_steps_give_one_pass():
    num, den = _resonance()
    rng = np.random.default_rng(4)
    x = rng.standard_normal(4000)
    scale = 1.0 + 0.01 * np.sin(np.arange(4000) / 300.0)  # many re-discretisations
    one = RateTrackingFilter(num, den, 1000.0).process(x, scale)
    f = RateTrackingFilter(num, den, 1000.0)
    parts = [f.process(x[:5], scale[:5]), np.array([f.step(float(x[5]), float(scale[5]))]),
             f.process(x[6:2500], scale[6:2500]), f.process(x[2500:], scale[2500:])]
    np.testing.assert_allclose(np.concatenate(parts), one, rtol=1e-9, atol=1e-12)
    g = RateTrackingFilter(num, den, 1000.0)
    stepped = [g.step(float(v), float(s)) for v, s in zip(x, scale)]
    np.testing.assert_allclose(stepped, one, rtol=1e-9, atol=1e-12)


def test_a_rate_change_keeps_the_state_so_the_output_does_not_step():
    # A constant input held for 1 s, then the rate estimate moves by 1 %: the continuous state
    # carries over and the output stays at the input. A direct-form filter re-designed with its
    # old state would ring (here by several percent of the input).
    num, den = _resonance()
    f = RateTrackingFilter(num, den, 1000.0)
    y = f.process(np.full(2000, 3.0), np.r_[np.ones(1000), np.full(1000, 1.01)])
    np.testing.assert_allclose(y, 3.0, rtol=1e-9)
    assert f.rate_scale == 1.01


def test_rate_tracking_filter_starts_in_steady_state_and_restarts():
    num, den = _resonance()
    f = RateTrackingFilter(num, den, 1000.0)
    np.testing.assert_allclose(f.process(np.full(10, 2.5), 1.0), 2.5, rtol=1e-12)
    f.restart()
    assert f.step(-1.0) == pytest.approx(-1.0, rel=1e-12)
