"""The one result shape (``labs.base.Result``) to storage and to HTTP, and back.

A finished run is stored as two parts:

- ``summary`` (JSON): metrics, dataset / series names and units, matrix names, tables, messages:
  everything of the result except its arrays. It is the body of the ``Run`` JSON of docs/API.md.
- ``data`` (bytes): every array of the result in one compressed blob (:func:`pack`), keyed by
  position (``d{i}_x``, ``d{i}_s{j}``, ``m{k}``), so :func:`unpack` rebuilds the result from the
  summary and the archive.

Nothing here knows about the database or FastAPI; the worker processes pack results with it, the
routers turn stored runs into JSON and CSV with it.
"""

from __future__ import annotations

import csv
import io
import json
import math
import threading
import zlib
from typing import Any, Iterable, Mapping, Sequence

import numpy as np
import zstandard

from labs.base import Dataset, Lab, Matrix, Metric, Result, Series, Table


class DataSelectionError(ValueError):
    """A request for data that does not exist (unknown dataset or signal); ``field`` names the query."""

    def __init__(self, field: str, message: str):
        super().__init__(message)
        self.field = field
        self.message = message


# --------------------------------------------------------------------------------------------
# JSON-safe scalars
# --------------------------------------------------------------------------------------------


def jsonable(value: Any) -> Any:
    """Plain JSON values: numpy scalars and arrays to Python, non-finite floats to None."""
    if value is None or isinstance(value, (bool, str)):
        return value
    if isinstance(value, np.bool_):
        return bool(value)
    if isinstance(value, (int, np.integer)):
        return int(value)
    if isinstance(value, (float, np.floating)):
        v = float(value)
        return v if math.isfinite(v) else None
    if isinstance(value, np.ndarray):
        return jsonable(value.tolist())
    if isinstance(value, Mapping):
        return {str(k): jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple, set)):
        return [jsonable(v) for v in value]
    if hasattr(value, "value") and isinstance(getattr(value, "value"), (str, int, float)):  # Enum
        return jsonable(value.value)
    return str(value)


def finite_list(values: np.ndarray) -> list[float | None]:
    """A float array as a list with NaN/inf as None (fast path when every value is finite)."""
    arr = np.asarray(values, dtype=float).reshape(-1)
    finite = np.isfinite(arr)
    if finite.all():
        return arr.tolist()
    return [v if ok else None for v, ok in zip(arr.tolist(), finite.tolist())]


# --------------------------------------------------------------------------------------------
# Summary (the Run JSON without arrays)
# --------------------------------------------------------------------------------------------


def summarize(result: Result) -> dict[str, Any]:
    """metrics, datasets (names and units, no values), matrices (names), tables and messages."""
    return {
        "metrics": {
            str(name): {
                "value": jsonable(m.value),
                "unit": m.unit,
                "label": m.label,
                "note": m.note,
            }
            for name, m in result.metrics.items()
        },
        "datasets": [
            {
                "name": d.name,
                "label": d.label,
                "x": {"name": d.x.name, "unit": d.x.unit, "label": d.x.label},
                "meta": jsonable(d.meta),
                "series": [{"name": s.name, "unit": s.unit, "label": s.label} for s in d.series],
            }
            for d in result.datasets
        ],
        "matrices": [{"name": m.name, "rows": list(m.rows), "cols": list(m.cols)} for m in result.matrices],
        "tables": [
            {"name": t.name, "columns": list(t.columns), "units": list(t.units), "rows": jsonable(t.rows)}
            for t in result.tables
        ],
        "messages": [str(m) for m in result.messages],
    }


# --------------------------------------------------------------------------------------------
# Arrays <-> bytes
# --------------------------------------------------------------------------------------------


# Packed float arrays: MAGIC, one JSON line {"keys": [...], "shapes": [...]}, then Zstandard (level 1)
# over the float64 bytes of every array, concatenated and byte-shuffled (byte 0 of every number,
# then byte 1, ...: the shuffle filter of HDF5 and Blosc). Packing is on every run's path: for the
# clutch start's 48 000 numbers zstd costs 0.5 ms (zlib level 1: 2.7 ms; np.savez_compressed: 7 ms,
# more than the model itself) for a smaller blob (72 kB; zlib 86 kB, npz 160 kB). Blobs of earlier
# versions (zlib, ``PACK_MAGIC_ZLIB``, and npz archives) are read as before.
PACK_MAGIC = b"VDLAB-F8S1\n"
PACK_MAGIC_ZLIB = b"VDLAB-F8Z1\n"
_ZSTD_LEVEL = 1
_codec = threading.local()  # one compressor per thread (not safe to share): its first use allocates


def _compressor() -> zstandard.ZstdCompressor:
    if not hasattr(_codec, "compressor"):
        _codec.compressor = zstandard.ZstdCompressor(level=_ZSTD_LEVEL)
    return _codec.compressor


def _shuffled(flat: np.ndarray) -> bytes:
    return np.ascontiguousarray(flat.view(np.uint8).reshape(-1, 8).T).tobytes()


def _unshuffled(raw_bytes: bytes, count: int) -> np.ndarray:
    raw = np.frombuffer(raw_bytes, dtype=np.uint8)
    return np.ascontiguousarray(raw.reshape(8, count).T).view("<f8").reshape(-1)


def pack(result: Result) -> bytes:
    """Every array of the result in one compressed blob (keys d{i}_x, d{i}_s{j}, m{k})."""
    arrays: dict[str, np.ndarray] = {}
    for i, d in enumerate(result.datasets):
        arrays[f"d{i}_x"] = np.asarray(d.x.values, dtype=float)
        for j, s in enumerate(d.series):
            arrays[f"d{i}_s{j}"] = np.asarray(s.values, dtype=float)
    for k, m in enumerate(result.matrices):
        arrays[f"m{k}"] = np.asarray(m.values)
    if any(a.dtype.kind != "f" for a in arrays.values()):  # e.g. an integer or complex matrix
        buf = io.BytesIO()
        np.savez_compressed(buf, **arrays)
        return buf.getvalue()
    header = {"keys": list(arrays), "shapes": [list(a.shape) for a in arrays.values()]}
    flat = np.concatenate([a.astype("<f8").reshape(-1) for a in arrays.values()]) if arrays else np.zeros(0)
    data = _compressor().compress(_shuffled(flat))
    return PACK_MAGIC + json.dumps(header).encode() + b"\n" + data


def _unpack_arrays(blob: bytes) -> dict[str, np.ndarray]:
    if blob.startswith(PACK_MAGIC):
        decompress = zstandard.ZstdDecompressor().decompress
    elif blob.startswith(PACK_MAGIC_ZLIB):
        decompress = zlib.decompress
    else:
        with np.load(io.BytesIO(blob), allow_pickle=False) as npz:
            return {k: npz[k] for k in npz.files}
    head, _, data = blob[len(PACK_MAGIC):].partition(b"\n")  # both magics have the same length
    header = json.loads(head)
    sizes = [int(np.prod(shape)) for shape in header["shapes"]]
    flat = _unshuffled(decompress(data), sum(sizes))
    arrays, start = {}, 0
    for key, shape, size in zip(header["keys"], header["shapes"], sizes):
        arrays[key] = flat[start:start + size].reshape(shape)
        start += size
    return arrays


def unpack(summary: Mapping[str, Any], blob: bytes | None) -> Result:
    """Rebuild the result from its stored summary and archive (arrays empty when blob is None)."""
    arrays: Mapping[str, np.ndarray] = _unpack_arrays(blob) if blob else {}
    empty = np.zeros(0)

    datasets = []
    for i, d in enumerate(summary.get("datasets", [])):
        x = Series(d["x"]["name"], d["x"]["unit"], arrays.get(f"d{i}_x", empty), d["x"].get("label", ""))
        series = [
            Series(s["name"], s["unit"], arrays.get(f"d{i}_s{j}", np.zeros(x.values.shape)), s.get("label", ""))
            for j, s in enumerate(d.get("series", []))
        ]
        datasets.append(Dataset(d["name"], x, series, d.get("label", ""), dict(d.get("meta") or {})))
    matrices = [
        Matrix(m["name"], arrays.get(f"m{k}", np.zeros((len(m["rows"]), len(m["cols"])))), list(m["rows"]),
               list(m["cols"]))
        for k, m in enumerate(summary.get("matrices", []))
    ]
    return Result(
        metrics={
            name: Metric(m.get("value"), m.get("unit", "-"), m.get("label", ""), m.get("note", ""))
            for name, m in summary.get("metrics", {}).items()
        },
        datasets=datasets,
        matrices=matrices,
        tables=[Table(t["name"], list(t["columns"]), list(t["units"]), list(t["rows"]))
                for t in summary.get("tables", [])],
        messages=list(summary.get("messages", [])),
    )


# --------------------------------------------------------------------------------------------
# Data for HTTP: JSON and CSV
# --------------------------------------------------------------------------------------------


def signal_names(result: Result) -> list[str]:
    """Every name ``?signals=`` accepts: series and x names of every dataset, matrix names."""
    names: list[str] = []
    for d in result.datasets:
        for s in [d.x, *d.series]:
            if s.name not in names:
                names.append(s.name)
    for m in result.matrices:
        if m.name not in names:
            names.append(m.name)
    return names


SIGNALS_NAMED = 5  # unknown signal names quoted in a 422


def _check_signals(signals: Iterable[str] | None, valid: Sequence[str]) -> list[str] | None:
    if signals is None:
        return None
    picked = [s.strip() for s in signals if s and s.strip()]
    known = set(valid)
    unknown = [s for s in picked if s not in known]
    if unknown:
        # The first few, each cut short: a 422 stays small however many names came (15,000 made 180 KB)
        named = ", ".join(repr(s[:64]) for s in unknown[:SIGNALS_NAMED])
        more = f" and {len(unknown) - SIGNALS_NAMED} more" if len(unknown) > SIGNALS_NAMED else ""
        raise DataSelectionError("signals", f"unknown signal(s) {named}{more}; valid: {', '.join(valid) or '(none)'}")
    return picked


def _series_json(s: Series) -> dict[str, Any]:
    return {"name": s.name, "unit": s.unit, "label": s.label, "values": finite_list(s.values)}


def decimation_index(n: int, max_points: int | None) -> np.ndarray | None:
    """Sample indices of a view with at most ``max_points`` of ``n`` samples (every k-th sample, the
    last one always kept), or None when the dataset is small enough. A view for drawing a long run
    (a whole driving cycle) in the browser; CSV and the undecimated JSON keep every sample."""
    if max_points is None or n <= max_points:
        return None
    step = int(np.ceil((n - 1) / max(max_points - 1, 1)))
    index = np.arange(0, n, step)
    if index[-1] != n - 1:
        index = np.append(index[: max_points - 1], n - 1)
    return index


def data_json(result: Result, signals: Iterable[str] | None = None, max_points: int | None = None) -> dict[str, Any]:
    """The ``RunData`` JSON: every dataset with x and series values, every matrix with values.

    ``signals`` picks series by name (the x of a dataset always comes along); datasets holding
    none of them are left out, and matrices are kept only when named. Non-finite numbers are None.
    ``max_points`` decimates each dataset to at most that many samples (its ``meta`` then carries
    ``decimated_from``: the number of samples the run has).
    """
    picked = _check_signals(signals, signal_names(result))
    datasets = []
    for d in result.datasets:
        series = d.series if picked is None else [s for s in d.series if s.name in picked]
        if picked is not None and not series and d.x.name not in picked:
            continue
        index = decimation_index(d.x.values.size, max_points)
        pick = (lambda v: v) if index is None else (lambda v, index=index: v[index])
        meta = jsonable(d.meta) if index is None else {**jsonable(d.meta), "decimated_from": int(d.x.values.size)}
        datasets.append(
            {
                "name": d.name,
                "label": d.label,
                "meta": meta,
                "x": {"name": d.x.name, "unit": d.x.unit, "values": finite_list(pick(d.x.values))},
                "series": [{"name": s.name, "unit": s.unit, "label": s.label, "values": finite_list(pick(s.values))}
                           for s in series],
            }
        )
    matrices = [
        {
            "name": m.name,
            "rows": list(m.rows),
            "cols": list(m.cols),
            "values": [finite_list(row) for row in np.atleast_2d(np.asarray(m.values, dtype=float))],
            # a state matrix (A or A:<system>) comes with its eigenvalues, for the page's table
            **({"eigen": eigen_rows(m.values, m.rows)} if m.name.partition(":")[0] == "A" else {}),
        }
        for m in result.matrices
        if picked is None or m.name in picked
    ]
    return {"datasets": datasets, "matrices": matrices}


def pick_dataset(result: Result, dataset: str | None) -> Dataset:
    """A dataset by name, or by 0-based index (several datasets share a name in a sweep)."""
    if not result.datasets:
        raise DataSelectionError("dataset", "this run has no datasets")
    described = ", ".join(
        f"{i}: {d.name}" + (f" ({d.label})" if d.label else "") for i, d in enumerate(result.datasets)
    )
    if dataset is None or dataset == "":
        return result.datasets[0]
    matches = [d for d in result.datasets if d.name == dataset]
    if len(matches) == 1:
        return matches[0]
    if len(matches) > 1:
        raise DataSelectionError(
            "dataset", f"{len(matches)} datasets are named {dataset!r} (a sweep); pick one by index: {described}"
        )
    if dataset.isdigit() and int(dataset) < len(result.datasets):
        return result.datasets[int(dataset)]
    raise DataSelectionError("dataset", f"unknown dataset {dataset!r}; valid (name or index): {described}")


def _csv_number(v: float) -> str:
    # repr gives the shortest text that reads back to the same float; non-finite cells stay empty
    # (as JSON has null), so a spreadsheet reads them as missing.
    return repr(v) if math.isfinite(v) else ""


def data_csv(result: Result, dataset: str | None = None, signals: Iterable[str] | None = None) -> str:
    """One dataset as CSV: x first, then the (picked) series; header cells are ``name [unit]``."""
    d = pick_dataset(result, dataset)
    valid = [d.x.name] + [s.name for s in d.series]
    picked = _check_signals(signals, valid)
    series = d.series if picked is None else [s for s in d.series if s.name in picked]
    columns = [d.x, *series]
    out = io.StringIO()
    writer = csv.writer(out, lineterminator="\n")
    writer.writerow([f"{c.name} [{c.unit}]" for c in columns])
    arrays = [c.values.tolist() for c in columns]
    for row in zip(*arrays):
        writer.writerow([_csv_number(v) for v in row])
    return out.getvalue()


# --------------------------------------------------------------------------------------------
# Matrices for MATLAB: state spaces as Dymola's dslin.mat, other matrices as MATLAB v4 variables
# --------------------------------------------------------------------------------------------


def state_space_groups(result: Result) -> dict[str, dict[str, Matrix]]:
    """Matrices named A, B, C, D (optionally ``A:<system>`` ...) grouped by system name ('' for none)."""
    groups: dict[str, dict[str, Matrix]] = {}
    for m in result.matrices:
        letter, _, system = m.name.partition(":")
        if letter in ("A", "B", "C", "D"):
            groups.setdefault(system, {})[letter] = m
    return {k: v for k, v in groups.items() if set(v) == {"A", "B", "C", "D"}}


def matrix_csv(result: Result, name: str) -> str:
    """One matrix as CSV: a header of column names (first cell ``name``), then each row's name and values."""
    for m in result.matrices:
        if m.name == name:
            out = io.StringIO()
            writer = csv.writer(out, lineterminator="\n")
            writer.writerow([m.name, *m.cols])
            for row_name, row in zip(m.rows, np.atleast_2d(np.asarray(m.values, dtype=float)).tolist()):
                writer.writerow([row_name, *[_csv_number(v) for v in row]])
            return out.getvalue()
    valid = ", ".join(repr(m.name) for m in result.matrices) or "(none: this run returns no matrices)"
    raise DataSelectionError("matrix", f"unknown matrix {name!r}; valid: {valid}")


def dslin_stem(system: str) -> str:
    """The file stem of one system's dslin.mat: "dslin", or "dslin_T_p_0.4_s" for system "T_p 0.4 s"
    (a run with several systems downloads several files; each says which it holds)."""
    # ASCII only: the name goes into a Content-Disposition header (latin-1), and frontend/js/views/matrices.js
    # dslinStem makes the same name
    slug = "".join(c if (c.isascii() and c.isalnum()) or c in "._-" else "_" for c in system).strip("_")
    return f"dslin_{slug}" if slug else "dslin"


def eigen_rows(A: np.ndarray, states: Sequence[str], top: int = 3) -> list[dict[str, Any]]:
    """The eigenvalues of a state matrix, least stable first, a complex pair once (positive imaginary
    part): value, damping ratio, natural frequency and the states that take part most (participation
    factors |v_ki w_ik| of the right and left eigenvectors, the largest ones down to half the largest)."""
    A = np.asarray(A, dtype=float)
    if A.ndim != 2 or A.shape[0] != A.shape[1] or not A.size or not np.all(np.isfinite(A)):
        return []
    lam, V = np.linalg.eig(A)
    W = np.linalg.pinv(V)  # rows: left eigenvectors
    share = np.abs(V * W.T)
    share = share / np.maximum(share.sum(axis=0, keepdims=True), 1e-300)
    out = []
    for k in np.lexsort((lam.imag, -lam.real)):
        z = lam[k]
        if z.imag < -1e-12 * max(1.0, abs(z)):
            continue
        wn = float(abs(z))
        col = share[:, k]
        order = [int(i) for i in np.argsort(-col)[:top] if col[i] >= 0.5 * col.max()]
        out.append({"real": float(z.real), "imag": float(max(z.imag, 0.0)), "damping": float(-z.real / wn) if wn > 0 else 0.0,
                    "natural_frequency": wn, "dominant_states": [str(states[i]) for i in order if i < len(states)]})
    return out


def data_mat(result: Result, system: str | None = None) -> tuple[bytes, str]:
    """(file bytes, file stem). A run with a state space (matrices A, B, C, D whose rows and
    columns name states, inputs and outputs) gives Dymola's dslin.mat for ``system`` (default: the
    first); a run with other matrices gives each as a MATLAB v4 variable with ``<name>_rows`` and
    ``<name>_cols`` name matrices."""
    import control
    import scipy.io

    from models.linear import char_matrix, dslin_bytes

    if not result.matrices:
        raise DataSelectionError("format", "this run returns no matrices; format=mat needs a run that does "
                                           "(e.g. a linearisation)")
    groups = state_space_groups(result)
    if groups:
        names = list(groups)
        if not system and len(names) == 1:
            system = names[0]
        elif not system:  # never one of several silently: the caller names the one it wants
            raise DataSelectionError("system", f"this run has {len(names)} state spaces; name one with system=: "
                                               + ", ".join(repr(n) for n in names))
        if system not in groups:
            raise DataSelectionError("system", f"unknown system {system!r}; valid: "
                                               + ", ".join(repr(n) for n in names))
        g = groups[system]
        sys = control.ss(g["A"].values, g["B"].values, g["C"].values, g["D"].values, states=list(g["A"].rows),
                         inputs=list(g["B"].cols), outputs=list(g["C"].rows))
        try:
            return dslin_bytes(sys), dslin_stem(system)
        except ValueError as exc:  # a name MATLAB v4 cannot hold (not latin-1)
            raise DataSelectionError("format", str(exc)) from None
    if system:
        raise DataSelectionError("system", "this run has no state space (matrices A, B, C, D)")
    out: dict[str, Any] = {}
    for m in result.matrices:
        key = "".join(c if c.isalnum() else "_" for c in m.name)[:50] or "M"
        out[key] = np.atleast_2d(np.asarray(m.values, dtype=float))
        out[f"{key}_rows"] = char_matrix(list(m.rows) or [""])
        out[f"{key}_cols"] = char_matrix(list(m.cols) or [""])
    buf = io.BytesIO()
    scipy.io.savemat(buf, out, format="4")
    return buf.getvalue(), "matrices"


# --------------------------------------------------------------------------------------------
# Parameters a student may see
# --------------------------------------------------------------------------------------------


def visible_parameters(lab: Lab | None, values: Mapping[str, Any]) -> dict[str, Any]:
    """``values`` without the lab's hidden parameters (all of them when the lab is unknown)."""
    if lab is None:
        return {}
    hidden = lab.hidden_parameters()
    return {k: v for k, v in values.items() if k not in hidden}
