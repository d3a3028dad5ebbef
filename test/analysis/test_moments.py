"""Statistics block by block (analysis/moments.py) equal the ones over the whole array."""
import numpy as np
import pytest

from sea_diagnostics.analysis.moments import (Lazy, Moments, ProcessMoments, blocks_of, select,
                                              window)
from sea_diagnostics.analysis.thresholds import (filtered, process_statistics, promise,
                                                 scaled_process)
from sea_diagnostics.core.filters import SosFilter, butter_lowpass_sos


def _lazy(x, size):
    """``x`` as a segment read in blocks of ``size``."""
    return Lazy(x.size, lambda: (x[k:k + size] for k in range(0, x.size, size)))


def _old_statistics(segments, fs):
    # the definition before blocks: over the segments put end to end, differences within each
    z = np.concatenate(segments)
    dz = np.concatenate([np.diff(s) for s in segments]) * fs
    s_dot = np.sqrt(np.mean(dz * dz))
    return z.mean(), z.std(), s_dot / (2 * np.pi * z.std()) * 3600.0


@pytest.mark.parametrize("size", [1, 7, 1000, 10 ** 6])
def test_moments_in_any_blocks_equal_the_two_pass_ones(size):
    x = np.random.default_rng(3).standard_normal(5001) * 4.0 + 1e3
    m = Moments()
    for b in blocks_of(_lazy(x, size)):
        m.add(b)
    assert m.n == x.size
    assert m.mean == pytest.approx(x.mean(), rel=1e-14)
    assert m.var == pytest.approx(x.var(), rel=1e-11)
    other = Moments()
    other.add(x[:10])
    other.merge(m)
    assert other.mean == pytest.approx(np.r_[x[:10], x].mean(), rel=1e-14)
    assert other.std == pytest.approx(np.r_[x[:10], x].std(), rel=1e-11)
    assert np.isnan(Moments().var) and np.isnan(Moments().std)


@pytest.mark.parametrize("size", [2, 333, 10 ** 6])
def test_process_statistics_of_lazy_segments_equal_the_whole_arrays(size):
    rng = np.random.default_rng(4)
    segs = [np.cumsum(rng.standard_normal(n)) * 0.01 for n in (1, 2, 900, 4000)]
    want = _old_statistics(segs, 1000.0)
    assert process_statistics(segs, 1000.0) == pytest.approx(want, rel=1e-10)
    assert process_statistics([_lazy(s, size) for s in segs], 1000.0) == \
        pytest.approx(want, rel=1e-10)
    pm = ProcessMoments()
    for s in segs:
        pm.add_segment(_lazy(s, size))
    assert pm.peak == max(s.max() for s in segs) and pm.n == sum(s.size for s in segs)
    # merged parts are segments of their own: no difference across them
    a, b = ProcessMoments(), ProcessMoments()
    a.add_segment(segs[2])
    b.add_segment(segs[3])
    a.merge(b)
    assert a.statistics(1000.0) == pytest.approx(_old_statistics(segs[2:], 1000.0), rel=1e-10)


def test_promise_and_the_scaled_process_read_lazily_give_the_arrays_answers():
    rng = np.random.default_rng(5)
    e = [np.abs(rng.standard_normal(n)) for n in (3000, 5000)]
    a = [np.abs(rng.standard_normal(n)) + 1.0 for n in (3000, 5000)]
    lazy = [scaled_process(_lazy(x, 256), _lazy(y, 256), 0.3) for x, y in zip(e, a)]
    arrays = [x - 0.3 * y for x, y in zip(e, a)]
    assert np.array_equal(np.concatenate(list(blocks_of(lazy[0]))), arrays[0])
    got = promise([lazy[:1], lazy[1:]], 1000.0, 2.5, two_sided=False)
    assert got == pytest.approx(promise([arrays[:1], arrays[1:]], 1000.0, 2.5, False),
                                rel=1e-10)


def test_a_window_of_a_filtered_lazy_segment_is_the_slice_of_the_whole_filter():
    x = np.random.default_rng(6).standard_normal(10_000)
    sos = butter_lowpass_sos(5.0, 1000.0)
    whole = SosFilter(sos).process(x)
    lazy = filtered(_lazy(x, 999), sos)
    for lo, hi in ((0, 10_000), (2500, 5000), (9990, 12_000), (3000, 3000)):
        w = window(lazy, lo, hi)
        got = np.concatenate(list(blocks_of(w)) or [np.empty(0)])
        assert w.size == got.size == max(0, min(hi, x.size) - lo)
        np.testing.assert_allclose(got, whole[lo:hi], rtol=1e-12, atol=1e-15)
    assert np.array_equal(window(x, 5, 9), x[5:9])


@pytest.mark.parametrize("name", ["normal", "ties", "two values", "wide", "adjacent"])
def test_select_is_exact_for_any_values(name):
    rng = np.random.default_rng(7)
    x = {"normal": rng.standard_normal(300_001),
         "ties": np.round(rng.standard_normal(200_000) * 3.0),
         "two values": np.r_[np.zeros(100_000), np.ones(100_001)],
         "wide": rng.standard_normal(90_000) ** 9,
         "adjacent": np.r_[np.full(80_000, 1.0), np.full(80_000, np.nextafter(1.0, 2.0))],
         }[name]
    x = rng.permutation(x)
    with_nan = np.r_[x[:1000], np.nan, x[1000:]]  # NaN is not a value

    def blocks():
        return (with_nan[k:k + 65_536] for k in range(0, with_nan.size, 65_536))
    order = np.sort(x)
    for k in (0, 1, x.size // 2, x.size - 1):
        assert select(blocks, k) == order[k]
    with pytest.raises(ValueError, match=r"cannot take value 300001 \(from 0\) of 300001"
                       if name == "normal" else r"cannot take value"):
        select(blocks, x.size)
