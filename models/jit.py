"""Compiling the few hot numeric kernels (numba), with the compiled code cached across processes.

``njit_cached`` is ``numba.njit(cache=True)``: the first process compiles (seconds) and writes the
machine code next to the source (``__pycache__``) or into ``NUMBA_CACHE_DIR``; later processes load
it. When no cache location is writable (a read-only install without a user cache directory) numba
refuses ``cache=True`` at decoration; the kernel is then compiled in every process instead of
failing to import."""

from __future__ import annotations

import warnings

import numba


def njit_cached(fn):
    try:
        return numba.njit(cache=True)(fn)
    except RuntimeError as err:  # "cannot cache function ...: no locator available"
        warnings.warn(f"numba cannot cache {fn.__name__} ({err}); it is compiled in each process", RuntimeWarning)
        return numba.njit(fn)
