"""result.npz as written by :func:`intrinsym.outputs.result_json.save_npz`: what numpy reads back."""

from __future__ import annotations

import io
import zipfile

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from intrinsym.outputs.result_json import save_npz

_dtypes = st.sampled_from([np.int32, np.int64, np.float64, np.bool_, np.uint8])
_arrays = _dtypes.flatmap(lambda dt: hnp.arrays(dt, hnp.array_shapes(min_dims=0, max_dims=3, min_side=0,
                                                                      max_side=6)))
_names = st.from_regex(r"[a-z][a-z0-9_]{0,12}", fullmatch=True)


@settings(max_examples=60, deadline=None)
@given(st.dictionaries(_names, _arrays, max_size=5))
def test_np_load_reads_back_every_array_as_numpy_savez_compressed_writes_it(arrays):
    ours, numpy_s = io.BytesIO(), io.BytesIO()
    save_npz(ours, arrays)
    np.savez_compressed(numpy_s, **arrays)
    ours.seek(0)
    numpy_s.seek(0)
    a, b = np.load(ours), np.load(numpy_s)
    assert sorted(a.files) == sorted(b.files) == sorted(arrays)
    for name in arrays:
        assert a[name].dtype == b[name].dtype and a[name].shape == b[name].shape
        np.testing.assert_array_equal(a[name], b[name])


def test_members_are_deflated():
    labels = np.repeat(np.arange(50, dtype=np.int32), 2000)  # runs, as pixel labels are
    buf = io.BytesIO()
    save_npz(buf, {"pixel_labels": labels})
    with zipfile.ZipFile(buf) as zf:
        info = zf.getinfo("pixel_labels.npy")
    assert info.compress_type == zipfile.ZIP_DEFLATED
    assert info.compress_size < labels.nbytes / 20
