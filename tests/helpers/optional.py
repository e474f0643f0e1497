"""The optional parts a test needs: skip where one is missing, fail in CI, where all are."""

from __future__ import annotations

import importlib
import os
from types import ModuleType

import pytest


def require(module: str, why: str) -> ModuleType:
    """Import ``module``; where it is missing, skip with ``why`` (in a test, or a whole test
    module when called at its top), except in CI (``CI`` set), where every test must run:
    there it fails."""
    try:
        return importlib.import_module(module)
    except ImportError as err:
        if os.environ.get("CI"):
            pytest.fail(f"{why}: {err} (CI must run this test)")
        pytest.skip(f"{why}: {err}", allow_module_level=True)
