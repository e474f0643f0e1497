"""Compiled inner loops: the steps' per-sample loops through numba, where it is installed.

The steps are written in NumPy, and the NumPy code is the reference. Its cost is the
temporaries: a step that samples a few hundred thousand points around its candidates
makes a dozen arrays of that size. With the ``fast`` extra (numba) installed, the hottest
of those loops run compiled instead, a few times faster, with the same result bit for bit
(``tests/test_compiled.py`` checks each loop against its NumPy reference, and whole
detections against each other). ``SKELGRASP_COMPILED=0`` in the environment (or
:func:`numpy_only`) runs the NumPy code; without numba it always runs, and numba is not
loaded until a loop runs.

A loop is compiled on its first call and cached beside its module (or in numba's cache
directory, ``NUMBA_CACHE_DIR``, where that is not writable): a second process loads it in
about half a second.
"""

from __future__ import annotations

import contextlib
import functools
import importlib
import importlib.util
import os
import warnings
from collections.abc import Callable, Iterator
from typing import Any, TypeVar

ENV = "SKELGRASP_COMPILED"
"""Set to ``0`` to run the NumPy code where numba is installed."""

_F = TypeVar("_F", bound=Callable)


def available() -> bool:
    """Whether numba is installed."""
    return importlib.util.find_spec("numba") is not None


_enabled: bool | None = False if os.environ.get(ENV) == "0" else None
"""Whether the loops run; None: wanted, not yet known whether numba loads."""


def enabled() -> bool:
    """Whether the compiled loops run (where they are wanted, the first call loads numba)."""
    global _enabled
    if _enabled is None:
        _enabled = _loads()
    return _enabled


def _loads() -> bool:
    """Whether numba is installed and loads; a numba that does not (built for another
    NumPy) is a warning, and the NumPy code runs."""
    if not available():
        return False
    try:
        importlib.import_module("numba")
    except Exception as err:  # noqa: BLE001 - any failure to load means: no loops
        warnings.warn(f"numba does not load ({err}): the NumPy code runs", RuntimeWarning,
                      stacklevel=3)
        return False
    return True


def kernel(function: _F) -> _F:
    """``function`` to be compiled on its first compiled call (no Python objects inside,
    released from the GIL, cached, dividing by zero as NumPy does, to inf or NaN), through
    :func:`interruptible`. The steps call it only where :func:`enabled`; numba is loaded
    then."""
    compiled: list[Any] = []

    @functools.wraps(function)
    def call(*args: object) -> object:
        if not compiled:
            numba = importlib.import_module("numba")
            compiled.append(interruptible(
                numba.njit(cache=True, nogil=True, error_model="numpy")(function)))
        return compiled[0](*args)

    return call  # type: ignore[return-value]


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


@contextlib.contextmanager
def _set(value: bool | None) -> Iterator[None]:
    global _enabled
    before, _enabled = _enabled, value
    try:
        yield
    finally:
        _enabled = before


def using() -> contextlib.AbstractContextManager[None]:
    """Run the compiled loops inside the block (process-wide; numba must be installed)."""
    if not _loads():
        raise RuntimeError("the compiled loops need numba: pip install 'skelgrasp[fast]'")
    return _set(True)


def numpy_only() -> contextlib.AbstractContextManager[None]:
    """Run the NumPy code inside the block (process-wide), to compare with the loops."""
    return _set(False)
