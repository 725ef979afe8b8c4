"""Stored result arrays: the shuffled-zstd blob round-trips bit for bit; older zlib and npz blobs still read."""

from __future__ import annotations

import io
import json
import zlib

import numpy as np

from backend.results import PACK_MAGIC, PACK_MAGIC_ZLIB, pack, summarize, unpack
from labs.base import Dataset, Matrix, Result, Series


def _result(n: int = 1001) -> Result:
    t = np.linspace(0.0, 3.0, n)
    y = np.sin(7 * t) * np.exp(-t)
    y[3], y[5], y[7] = np.nan, np.inf, -np.inf
    return Result(datasets=[Dataset("time", Series("time", "s", t), [Series("y", "-", y), Series("z", "-", -0.0 * t)]),
                            Dataset("empty", Series("f", "Hz", np.zeros(0)), [])],
                  matrices=[Matrix("A", np.array([[1.5, -2.0], [1e-300, 1e300]]), ["a", "b"], ["a", "b"])])


def _same(a: Result, b: Result) -> None:
    for d, e in zip(a.datasets, b.datasets, strict=True):
        for s, r in zip([d.x, *d.series], [e.x, *e.series], strict=True):
            # bit for bit: NaN, the infinities and -0.0 included
            assert s.values.tobytes() == r.values.tobytes()
    for m, k in zip(a.matrices, b.matrices, strict=True):
        assert np.asarray(m.values).tobytes() == np.asarray(k.values).tobytes() and k.values.shape == (2, 2)


def test_round_trip_is_exact_and_smaller_than_the_raw_numbers():
    result = _result()
    blob = pack(result)
    assert blob.startswith(PACK_MAGIC)
    _same(result, unpack(summarize(result), blob))
    raw = 8 * result.n_points()
    assert len(blob) < raw  # a smooth signal compresses


def test_an_empty_result_packs():
    r = Result()
    assert unpack(summarize(r), pack(r)).datasets == []


def test_blobs_stored_before_as_npz_still_unpack():
    result = _result()
    arrays = {"d0_x": result.datasets[0].x.values, "d0_s0": result.datasets[0].series[0].values,
              "d0_s1": result.datasets[0].series[1].values, "d1_x": result.datasets[1].x.values,
              "m0": result.matrices[0].values}
    buf = io.BytesIO()
    np.savez_compressed(buf, **arrays)
    _same(result, unpack(summarize(result), buf.getvalue()))


def test_a_non_float_matrix_keeps_its_type():
    r = Result(matrices=[Matrix("counts", np.array([[1, 2], [3, 4]]), ["r1", "r2"], ["c1", "c2"])])
    back = unpack(summarize(r), pack(r)).matrices[0].values
    assert back.dtype.kind == "i" and back.tolist() == [[1, 2], [3, 4]]


def test_blobs_stored_before_as_shuffled_zlib_still_unpack():
    # The format of vdlab before zstd, written here the way it was: header line, then zlib over the
    # byte-shuffled float64 bytes (byte 0 of every number, then byte 1, ...).
    result = _result()
    arrays = [result.datasets[0].x.values, *(s.values for s in result.datasets[0].series),
              result.datasets[1].x.values, result.matrices[0].values]
    keys = ["d0_x", "d0_s0", "d0_s1", "d1_x", "m0"]
    flat = np.concatenate([np.asarray(a, "<f8").reshape(-1) for a in arrays])
    shuffled = bytes(b for k in range(8) for b in flat.tobytes()[k::8])
    header = {"keys": keys, "shapes": [list(np.shape(a)) for a in arrays]}
    blob = PACK_MAGIC_ZLIB + json.dumps(header).encode() + b"\n" + zlib.compress(shuffled, 1)
    assert PACK_MAGIC_ZLIB != PACK_MAGIC
    _same(result, unpack(summarize(result), blob))
