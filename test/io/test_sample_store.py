"""A joint's samples spilled to disk block by block read back as they went in."""
import pickle

import numpy as np
import pytest

from sea_diagnostics.io.recording import JointRecord
from sea_diagnostics.io.sample_store import SampleStore


def _record(n, start=0):
    k = np.arange(start, start + n, dtype=float)
    return JointRecord(k * 1e-3, {"theta_m": np.sin(k), "tau_sea": np.where(k % 7, k, np.nan)})


def test_blocks_appended_read_back_whole_by_range_and_in_blocks(tmp_path):
    store = SampleStore(tmp_path / "store")
    whole = _record(1000)
    for a, b in ((0, 1), (1, 400), (400, 400), (400, 1000)):
        store.append("j", whole.load(a, b))
    assert store.size("j") == 1000 and store.size("none") == 0
    part = store.part("j")
    got = part.load()
    assert np.array_equal(got.t, whole.t)
    for k in whole.signals:
        np.testing.assert_array_equal(got.signals[k], whole.signals[k])  # NaN where NaN
    sub = part.sub(250, 900)
    assert sub.size == 650 and np.array_equal(sub.load(10, 20).t, whole.t[260:270])
    blocks = list(sub.blocks(300))
    assert [b.size for b in blocks] == [300, 300, 50]
    assert np.array_equal(np.concatenate([b.t for b in blocks]), whole.t[250:900])
    assert np.array_equal(np.concatenate(list(sub.column("theta_m", 64))),
                          whole.signals["theta_m"][250:900])
    # a reference to the samples, small enough for another process
    again = pickle.loads(pickle.dumps(sub))
    assert np.array_equal(again.load().signals["theta_m"], whole.signals["theta_m"][250:900])
    assert store.part("j", 990, 5000).size == 10 and part.sub(700, 600).size == 0
    assert part.sub(1, 1).load().t.size == 0


def test_a_record_in_memory_is_a_part_too():
    whole = _record(100)
    assert whole.size == 100 and whole.sub(10, 20).size == 10
    assert [b.size for b in whole.blocks(40)] == [40, 40, 20]
    assert np.array_equal(np.concatenate(list(whole.column("t", 33))), whole.t)


def test_a_block_with_other_signals_is_refused(tmp_path):
    store = SampleStore(tmp_path)
    store.append("j", _record(5))
    with pytest.raises(ValueError, match=r"j: a block with signals theta_m after blocks with "
                                         r"theta_m, tau_sea"):
        store.append("j", JointRecord(np.zeros(2), {"theta_m": np.zeros(2)}))


def test_a_folder_used_before_holds_none_of_its_samples_for_a_new_store(tmp_path):
    SampleStore(tmp_path).append("k", _record(3))
    store = SampleStore(tmp_path)
    store.append("k", _record(2, start=10))
    store.append("k", _record(1, start=20))
    assert np.array_equal(store.part("k").load().t, np.array([10.0, 11.0, 20.0]) * 1e-3)


def test_a_folder_that_cannot_be_written_is_named(tmp_path, monkeypatch):
    import tempfile

    from sea_diagnostics.io.sample_store import StoreError, scratch_folder

    blocker = tmp_path / "file"
    blocker.write_text("not a folder", encoding="utf-8")
    store = SampleStore(tmp_path)
    store.folder = blocker  # (a folder that became a file after the store was made)
    with pytest.raises(StoreError, match=r"cannot keep samples in .*file: .* \(about 8 bytes "
                                         r"per sample and signal; TMPDIR chooses where\)"):
        store.append("k", _record(3))
    monkeypatch.setattr(tempfile, "tempdir", str(blocker / "tmp"))
    with pytest.raises(StoreError, match=r"cannot make a temporary folder for the samples in "
                                         r".*file/tmp: .*\(TMPDIR chooses where\)"):
        with scratch_folder():
            pass
