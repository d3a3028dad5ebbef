"""The min/max envelope: each column's least and largest sample, in any blocks."""
import numpy as np
import pytest

from sea_diagnostics.analysis.envelope import Envelope


def _brute(t, v, t0, width, m):
    """Least and largest of ``v`` in each column ``[t0 + k width, t0 + (k + 1) width)``."""
    k = np.floor((t - t0) / width).astype(int)
    lo = np.array([np.nanmin(v[k == j]) if np.isfinite(v[k == j]).any() else np.nan
                   for j in range(m)])
    hi = np.array([np.nanmax(v[k == j]) if np.isfinite(v[k == j]).any() else np.nan
                   for j in range(m)])
    return lo, hi


@pytest.mark.parametrize("block", [1, 37, 1000, 20_000])
def test_every_column_holds_the_least_and_largest_sample_whatever_the_blocks(block):
    rng = np.random.default_rng(7)
    n = 20_000
    t = 50.0 + np.arange(n) * 1e-3
    v = rng.normal(size=n)
    v[rng.integers(0, n, 300)] = np.nan  # missing values are no values
    env = Envelope(100, ["x"])
    for a in range(0, n, block):
        env.add(t[a:a + block], {"x": v[a:a + block]})
    c, lo, hi = env.columns()
    assert 100 <= c.size <= 200  # between `columns` and twice as many
    width = c[1] - c[0]
    assert c[0] == pytest.approx(50.0 + width / 2)
    want_lo, want_hi = _brute(t, v, 50.0, width, c.size)
    np.testing.assert_array_equal(lo["x"], want_lo)
    np.testing.assert_array_equal(hi["x"], want_hi)
    # every sample's value is within its column's band: every peak is drawn
    assert np.nanmax(v) == np.nanmax(hi["x"]) and np.nanmin(v) == np.nanmin(lo["x"])


def test_one_block_fills_half_the_columns_and_stamps_out_of_order_still_count():
    env = Envelope(10, ["x", "y"])
    t = np.linspace(0.0, 1.0, 101)
    env.add(t, {"x": t, "y": -t})
    c, lo, hi = env.columns()
    assert c.size == 11  # 10 columns and the last stamp's, on the edge
    assert hi["x"][-1] == 1.0 and lo["y"][-1] == -1.0 and lo["x"][0] == 0.0
    env.add(np.array([0.55, 0.05]), {"x": np.array([9.0, -9.0]), "y": np.array([0.0, 0.0])})
    _, lo2, hi2 = env.columns()
    assert hi2["x"][5] == 9.0 and lo2["x"][0] == -9.0


def test_an_empty_envelope_and_a_bad_number_of_columns():
    c, lo, hi = Envelope(3, ["x"]).columns()
    assert c.size == 0 and lo["x"].size == 0 and hi["x"].size == 0
    for bad in (0, 2.5, True):
        with pytest.raises(ValueError, match=r"columns must be an int >= 1, got"):
            Envelope(bad, ["x"])
