"""Where a run's files go: never over a file the run reads, never over one it did not write.

A run (one ``detect``, ``live`` or ``demo``) claims each output path before writing it. A
path that is one of the run's inputs is refused (:class:`~skelgrasp.errors.InputError`:
writing there would destroy what the user gave). A path where a file already stands, from an
earlier run or from the user, is not replaced either: the run takes the first free name
``stem_2.ext``, ``stem_3.ext``, ... instead, and says which.
"""

from __future__ import annotations

import os
from collections.abc import Iterable
from pathlib import Path

from skelgrasp.errors import InputError


def _key(path: Path) -> Path:
    """One name for one file, however it was spelt (relative, ``..``, a link)."""
    return Path(os.path.realpath(path))


class OutputPaths:
    """The output names of one run, given every path the run reads (``inputs``)."""

    def __init__(self, inputs: Iterable[str | Path] = ()) -> None:
        self._inputs = {_key(Path(p)) for p in inputs}
        self._claimed: set[Path] = set()

    def add_inputs(self, paths: Iterable[str | Path]) -> None:
        """More paths the run reads (a frame's files, known once the frame is named)."""
        self._inputs.update(_key(Path(p)) for p in paths)

    def refuse_input(self, path: str | Path, what: str) -> None:
        """Raise :class:`InputError` if ``path`` is a file the run reads (checked before
        the run starts, so that nothing is written at all)."""
        if _key(Path(path)) in self._inputs:
            raise InputError(f"{what} {path} is an input of this run: writing there would "
                             f"overwrite it; name another file or folder")

    def claim(self, path: str | Path, what: str) -> Path:
        """A path to write ``what`` (``--out``, ``--overlay``...) to: ``path`` itself if
        nothing stands there and this run has not claimed it, else the first free
        ``stem_K.ext``. Raises :class:`InputError` if ``path`` is a file the run reads.

        Returns
        -------
        Path
            Where to write: ``path`` or ``path``'s ``stem_K.ext`` (K from 2), claimed for this run
            so that no later output takes it.
        """
        path = Path(path)
        self.refuse_input(path, what)
        taken = self._claimed | self._inputs
        candidate, k = path, 1
        while candidate.exists() or _key(candidate) in taken:
            k += 1
            candidate = path.with_name(f"{path.stem}_{k}{path.suffix}")
        self._claimed.add(_key(candidate))
        return candidate
