"""Compiled inner loops: the steps' per-sample loops through numba, where it is installed.

The steps are written in NumPy, and the NumPy code is the reference. Its cost is the
temporaries: a step that samples a few hundred thousand points around its candidates
makes a dozen arrays of that size. Where the ``fast`` extra (numba) is installed, the
hottest of those loops run compiled instead, a few times faster, with the same result bit
for bit (``tests/test_compiled.py`` checks each loop against its NumPy reference, and
whole detections against each other). Without numba, or with ``SKELGRASP_COMPILED=0`` in
the environment, the NumPy code runs.

The loops are compiled on their first call and cached beside their module (or in numba's
cache directory, ``NUMBA_CACHE_DIR``, where that is not writable): a second process loads
them in milliseconds.
"""

from __future__ import annotations

import contextlib
import functools
import importlib.util
import os
from collections.abc import Callable, Iterator
from typing import TypeVar

ENV = "SKELGRASP_COMPILED"
"""Set to ``0`` to run the NumPy code although numba is installed (numba is then not even
loaded, which saves its memory)."""

if os.environ.get(ENV, "1") != "0" and importlib.util.find_spec("numba") is not None:
    import numba
else:  # the core install, or turned off: NumPy only
    numba = None

_F = TypeVar("_F", bound=Callable)
_enabled = numba is not None


def kernel(function: _F) -> _F:
    """``function`` compiled (:func:`inner`), called through :func:`interruptible`; or
    itself where numba is not installed (the steps then run their NumPy code)."""
    if numba is None:
        return function
    return interruptible(inner(function))


def inner(function: _F) -> _F:
    """``function`` compiled (no Python objects inside, released from the GIL, cached, and
    dividing by zero as NumPy does, to inf or NaN), as the compiled loops call each other;
    or itself where numba is not installed."""
    if numba is None:
        return function
    return numba.njit(cache=True, nogil=True, error_model="numpy")(function)


def interruptible(loop: _F) -> _F:
    """``loop`` (compiled), raising KeyboardInterrupt for a Ctrl-C that arrived while it ran.

    Python raises a pending KeyboardInterrupt in the next Python code that runs; when that
    is one of numba's own callbacks as a loop returns, numba reports a SystemError caused
    by it instead."""

    @functools.wraps(loop)
    def call(*args: object) -> object:
        try:
            return loop(*args)
        except SystemError as err:
            cause: BaseException | None = err
            while cause is not None:
                if isinstance(cause, KeyboardInterrupt):
                    raise KeyboardInterrupt from err
                cause = cause.__cause__ or cause.__context__
            raise

    return call  # type: ignore[return-value]


def enabled() -> bool:
    """Whether the compiled loops run."""
    return _enabled


def available() -> bool:
    """Whether numba is installed (whether or not it is turned off)."""
    return importlib.util.find_spec("numba") is not None


@contextlib.contextmanager
def numpy_only() -> Iterator[None]:
    """Run the NumPy code inside the block (to compare with the compiled loops)."""
    global _enabled
    before, _enabled = _enabled, False
    try:
        yield
    finally:
        _enabled = before
