"""Fault models: each kind does what the table in faults.py says, in chunks of any size."""
import numpy as np
import pytest

from sea_diagnostics.sim.faults import FaultInjector, FaultSpec

T = np.arange(10) / 10.0  # 0.0 .. 0.9 s
Y = np.linspace(1.0, 2.0, 10)


def apply(spec, chunks=(10,), seed=0):
    inj = FaultInjector([spec], np.random.SeedSequence(seed))
    out, k = [], 0
    for n in chunks:
        out.append(inj.apply(T[k:k + n], {"tau_sea": Y[k:k + n], "i_m": Y[k:k + n]})["tau_sea"])
        k += n
    return np.concatenate(out)


@pytest.mark.parametrize("kind, magnitude, expected", [
    ("bias", 2.0, np.where(T >= 0.5, Y + 2.0, Y)),
    ("drift", 3.0, np.where(T >= 0.5, Y + 3.0 * (T - 0.5), Y)),
    ("gain", 0.5, np.where(T >= 0.5, 0.5 * Y, Y)),
    ("stuck", 0.0, np.where(T >= 0.5, Y[5], Y)),
    ("dropout", 0.0, np.where(T >= 0.5, np.nan, Y)),
])
def test_fault_kinds(kind, magnitude, expected):
    spec = FaultSpec("tau_sea", kind, 0.5, magnitude)
    np.testing.assert_allclose(apply(spec), expected, rtol=1e-12)
    # The stuck value is captured once and kept across chunk boundaries.
    np.testing.assert_allclose(apply(spec, chunks=(3, 3, 1, 3)), expected, rtol=1e-12)


def test_noise_fault_is_seeded_and_chunk_invariant():
    spec = FaultSpec("tau_sea", "noise", 0.5, 0.1)
    a = apply(spec)
    np.testing.assert_array_equal(a[:5], Y[:5])
    assert np.all(a[5:] != Y[5:])
    np.testing.assert_allclose(apply(spec, chunks=(4, 6)), a, rtol=1e-12)
    assert not np.array_equal(apply(spec, seed=1), a)


def test_flicker_is_the_stuck_value_and_a_toggling_bit_seeded_and_chunk_invariant():
    spec = FaultSpec("tau_sea", "flicker", 0.5, 0.01)
    a = apply(spec)
    np.testing.assert_array_equal(a[:5], Y[:5])
    bits = (a[5:] - Y[5]) / 0.01
    np.testing.assert_allclose(bits, np.round(bits), atol=1e-9)
    assert set(np.round(bits).tolist()) <= {0.0, 1.0}
    np.testing.assert_allclose(apply(spec, chunks=(4, 6)), a, rtol=1e-12)
    long = FaultInjector([spec], np.random.SeedSequence(0)).apply(
        np.arange(1000) / 10.0, {"tau_sea": np.ones(1000)})["tau_sea"]
    assert 0.4 < np.mean(long[5:] > 1.0) < 0.6  # the bit is set on about half the samples


def test_fault_on_one_sensor_leaves_the_others():
    inj = FaultInjector([FaultSpec("tau_sea", "bias", 0.0, 1.0)], np.random.SeedSequence(0))
    out = inj.apply(T, {"tau_sea": Y, "i_m": Y})
    np.testing.assert_array_equal(out["i_m"], Y)


def test_none_injects_nothing_and_replacing_forgets_the_stuck_value():
    inj = FaultInjector([FaultSpec("none")], np.random.SeedSequence(0))
    assert inj.faults == ()
    inj.set_faults([FaultSpec("tau_sea", "stuck", 0.0)])
    assert inj.apply(T[:2], {"tau_sea": Y[:2]})["tau_sea"][1] == Y[0]
    inj.set_faults([FaultSpec("tau_sea", "stuck", 0.0)])
    assert inj.apply(T[5:7], {"tau_sea": Y[5:7]})["tau_sea"][1] == Y[5]
