"""The CUSUM evaluation (core/sequential.py): its recursion, chunking, start and parameters."""
import math

import numpy as np
import pytest

from sea_diagnostics.core.filters import butter_lowpass_sos
from sea_diagnostics.core.params import CusumParams, JointParams
from sea_diagnostics.core.sequential import CAP, CusumEvaluator, reflected_sum
from sea_diagnostics.core.validation import ParameterError


def recursion(x, g, cap):
    out = []
    for v in x:
        g = min(cap, max(0.0, g + v))
        out.append(g)
    return np.array(out), g


@pytest.mark.parametrize("seed, shift", [(1, 0.0), (2, 0.4), (3, -0.1)])
def test_the_closed_form_is_the_recursion_through_the_cap(seed, shift):
    # A shift that drives the sum into the cap and out again, over more than one block.
    rng = np.random.default_rng(seed)
    x = rng.standard_normal(10000) - 0.25 + shift * (np.arange(10000) % 3000 > 1500)
    got, last = reflected_sum(x, 2.0, 30.0)
    want, want_last = recursion(x, 2.0, 30.0)
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-9)
    assert last == pytest.approx(want_last, abs=1e-9)
    if shift > 0.3:
        assert (got == 30.0).any()


def evaluator(**kw):
    params = dict(threshold=10.0, sigma=0.5, mean=0.1, drift=0.25, whitening=(0.5, -0.2))
    params.update(kw)
    hold, gain = params.pop("hold", 0), params.pop("gain", 0.0)
    return CusumEvaluator(CusumParams(**params), 1000.0, hold, gain,
                          butter_lowpass_sos(5.0, 1000.0))


def test_chunks_of_any_size_and_single_samples_give_one_pass():
    rng = np.random.default_rng(4)
    r = 0.5 * rng.standard_normal(6000) + 2.0 * (np.arange(6000) > 3000)
    whole, h = evaluator(hold=20).process(r)
    assert h == 10.0 and (whole == CAP * 10.0).any()  # through the cap
    ev = evaluator(hold=20)
    parts, k = [], 0
    while k < r.size:
        n = int(rng.integers(1, 300))
        parts.append(ev.process(r[k:k + n])[0] if n > 1 else [ev.process(float(r[k]))[0]])
        k += n
    np.testing.assert_allclose(np.concatenate(parts), whole, rtol=0, atol=1e-9)


def test_chunks_and_samples_agree_with_an_allowance_that_grows_with_the_excitation():
    rng = np.random.default_rng(5)
    n = 5000
    x = 10.0 * np.sin(2 * np.pi * 0.5 * np.arange(n) / 1000.0)
    r = 0.5 * rng.standard_normal(n) + 0.1 * x + 1.5 * (np.arange(n) > 2500)
    whole, _ = evaluator(gain=0.08).process(r, x)
    ev = evaluator(gain=0.08)
    parts, k = [], 0
    while k < n:
        m = int(rng.integers(1, 200))
        parts.append(ev.process(r[k:k + m], x[k:k + m])[0] if m > 1
                     else [ev.process(float(r[k]), float(x[k]))[0]])
        k += m
    np.testing.assert_allclose(np.concatenate(parts), whole, rtol=0, atol=1e-9)


def test_a_relative_model_error_under_the_gain_is_never_summed():
    # r = d x, a gain-like parameter's relative error d: with sigma 1, no whitening, z = d x
    # and the allowance is 0.25 + d LPF{|x|}. |x| - LPF{|x|} is the low-pass's lag on a slow
    # sine, d 10 x 2 pi 0.25 Hz x ~0.05 s = 0.04 << 0.25, so the sums stay at 0. Without the
    # gain, d |x| = 0.5 at the peaks is 0.25 over the drift: it sums past h.
    t = np.arange(8000) / 1000.0
    x = 10.0 * np.sin(2 * np.pi * 0.25 * t)
    r = 0.05 * x
    plain = dict(mean=0.0, sigma=1.0, whitening=())
    assert evaluator(gain=0.05, **plain).process(r, x)[0].max() == 0.0
    assert evaluator(gain=0.0, **plain).process(r, x)[0].max() > 10.0


def test_a_constant_shift_is_found_after_h_over_its_size_less_the_drift():
    # Whitened, r = b gives w = b (1 - sum a) = 0.7 b once the history holds b; with mean 0,
    # sigma 1, drift k, g+ grows by 0.7 b - k per sample: over h = 10 after ceil(10 / that).
    ev = evaluator(mean=0.0, sigma=1.0, whitening=(0.5, -0.2))
    b = 2.0
    e, _ = ev.process(np.full(40, b))
    step = 0.7 * b - 0.25
    first = int(np.argmax(e > 10.0))
    assert first + 1 == math.ceil(10.0 / step)
    np.testing.assert_allclose(e[:5], step * np.arange(1, 6), rtol=1e-12)
    assert ev.statistics == (pytest.approx(CAP * 10.0), 0.0)


def test_the_start_is_steady_and_held_then_a_restart_forgets():
    ev = evaluator(hold=5)
    e, _ = ev.process(np.full(20, 3.0))
    assert (e[:5] == 0.0).all() and (e[5:] > 0.0).all()
    ev.restart()
    assert ev.process(3.0)[0] == 0.0  # held again; the old g is not carried over
    ev2 = evaluator(hold=0)
    ev2.process(np.full(50, 30.0))
    ev2.restart()
    assert ev2.process(0.1)[0] == pytest.approx(0.0)  # z = 0 at the mean: nothing summed


def test_a_negative_shift_is_summed_by_the_other_side():
    ev = evaluator(mean=0.0, sigma=1.0, whitening=())
    e, _ = ev.process(np.full(10, -1.25))
    np.testing.assert_allclose(e, np.arange(1, 11) * 1.0)
    assert ev.statistics[0] == 0.0


BASE = {"gear_ratio": 100.0, "k_eq": 80.0, "k_sea": 90.0, "inertia": 0.1, "damping": 0.01,
        "k_t": 0.1, "resistance": 1.0, "k_e": 0.01,
        "threshold": {"torsional_spring": 1.0, "joint_dynamics": 1.0, "electrical_motor": 1.0}}


def joint(**cusum):
    return JointParams.from_mapping("j", dict(BASE, **cusum))


def test_parameters_make_a_cusum_only_where_asked():
    j = joint(evaluation={"joint_dynamics": "cusum"},
              cusum={"threshold": {"joint_dynamics": 9.0}, "sigma": {"joint_dynamics": 0.2},
                     "whitening": {"joint_dynamics": [0.3, 0.1]},
                     "sigma.electrical_motor": 5.0})
    assert set(j.cusum) == {"joint_dynamics"}
    assert j.cusum["joint_dynamics"] == CusumParams(9.0, 0.2, 0.0, 0.25, (0.3, 0.1))
    # a constraint that is not enabled is not evaluated, whatever its evaluation says
    off = joint(evaluation={"motor_dynamics": "cusum"})
    assert off.cusum == {}


@pytest.mark.parametrize("given, match", [
    ({"evaluation.torsional_spring": "cusum", "cusum.sigma.torsional_spring": 1.0},
     r"j\.cusum\.threshold\.torsional_spring is missing; it must be a number > 0"),
    ({"evaluation.torsional_spring": "cusum", "cusum.threshold.torsional_spring": 8.0},
     r"j\.cusum\.sigma\.torsional_spring is missing; it must be a number > 0 N·m"),
    ({"evaluation.torsional_spring": "cusum_fast"},
     r"j\.evaluation\.torsional_spring must be one of lowpass, cusum, both; got 'cusum_fast'"),
    ({"cusum.drift.electrical_motor": -1.0},
     r"j\.cusum\.drift\.electrical_motor must be > 0, got -1\.0"),
    ({"evaluation.torsional_spring": "cusum", "cusum.threshold.torsional_spring": 8.0,
      "cusum.sigma.torsional_spring": 1.0, "cusum.whitening.torsional_spring": [0.7, 0.4]},
     r"j\.cusum\.whitening\.torsional_spring must pass a constant shift of the residual "
     r"through \(1 - sum of the coefficients > 0\), got a sum of 1\.1"),
    ({"cusum.whitening.joint_dynamics": "0.5"},
     r"j\.cusum\.whitening\.joint_dynamics must be a list of numbers, got '0\.5'"),
])
def test_bad_cusum_parameters_are_named(given, match):
    with pytest.raises(ParameterError, match=match):
        joint(**given)
