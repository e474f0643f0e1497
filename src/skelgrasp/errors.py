"""The one exception type for unusable input: its message names the problem in plain words."""

from __future__ import annotations

import importlib
from typing import Any


class InputError(ValueError):
    """Input that cannot be processed: wrong shape or unit, missing file, bad intrinsics, ...

    The command line turns it into one line on stderr and exit status 2.
    """


def optional_module(module: str, *, needs: str, hint: str) -> Any:
    """An optional extra's module, or an :class:`InputError` saying what needs it (``needs``,
    e.g. "the live view needs the optional view extra") and how to install it (``hint``).

    Parameters
    ----------
    module : str
        The module's dotted name.
    needs : str
        What needs it, the message's head.
    hint : str
        How to install it, the message's tail.

    Returns
    -------
    module
        The imported module.
    """
    try:
        return importlib.import_module(module)
    except ImportError as exc:
        raise InputError(f"{needs} ({exc}): {hint}") from None
