"""Round results on disk, one JSON line per finished try, so that a killed run loses nothing.

``rounds.jsonl`` holds one line per try of a round: ``{"key", "point", "try", "ok", "result"}``
for a round that ran (``result``: the whole :class:`RoundResult`), ``{"key", "point", "try",
"ok": false, "reason"}`` for one that raised. Each line is flushed and synced as it is
written; a line cut short by a kill is ignored when the file is read back.
"""

from __future__ import annotations

import hashlib
import json
import os
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

from skelgrasp.sim.benchmark import BenchmarkConfig, RoundJob, RoundResult
from skelgrasp.sim.episode import Attempt
from skelgrasp.sim.objects import Skipped

MAX_TRIES = 2
"""A round that fails (an exception, or a physics blow-up) is tried once more, no more."""


def round_key(config: BenchmarkConfig, job: RoundJob) -> str:
    """A name for a round that changes with anything that fixes its numbers (not with the
    number of rounds planned, the output folder or the worker count).

    Returns
    -------
    str
        20 hex digits of a SHA-256 of the round's settings.
    """
    record = asdict(config)
    # The gripper the round runs, chosen or the cell's: the keys of rounds stored before
    # it was derived on demand held it the same way.
    record["gripper"] = asdict(config.gripper_spec)
    for name in ("plans", "frames_dir", "strategies"):
        record.pop(name)
    text = json.dumps({"config": record, "job": asdict(job)}, sort_keys=True, default=str)
    return hashlib.sha256(text.encode()).hexdigest()[:20]


def result_record(result: RoundResult) -> dict[str, Any]:
    """A :class:`RoundResult` as plain JSON data."""
    return asdict(result)


def result_from_record(record: dict[str, Any]) -> RoundResult:
    """The :class:`RoundResult` of :func:`result_record` (exactly: floats survive JSON)."""
    job = dict(record["job"])
    job["objects"] = tuple(job["objects"])
    attempts = []
    for a in record["attempts"]:
        a = dict(a)
        if a["grasp_xyz_m"] is not None:
            a["grasp_xyz_m"] = tuple(a["grasp_xyz_m"])
        attempts.append(Attempt(**a))
    return RoundResult(job=RoundJob(**job), objects=tuple(record["objects"]),
                       cleared=tuple(record["cleared"]), non_convex=tuple(record["non_convex"]),
                       attempts=tuple(attempts), end=record["end"],
                       skipped=tuple(Skipped(**s) for s in record["skipped"]),
                       wall_s=record["wall_s"])


@dataclass
class RoundState:
    """What the file says of one round: its tries so far and its last result or reason."""

    tries: int = 0
    result: RoundResult | None = None
    reason: str = ""

    @property
    def done(self) -> bool:
        """A valid result, or no tries left."""
        return (self.result is not None and self.result.valid) or self.tries >= MAX_TRIES


class RoundStore:
    """The rounds of one run folder: read back at the start, appended to as they finish."""

    def __init__(self, path: Path) -> None:
        self.path = path
        self.states: dict[str, RoundState] = {}
        if path.exists():
            text = path.read_text()
            if text and not text.endswith("\n"):
                # A line cut short by a kill: the next one starts on a line of its own.
                with path.open("a") as handle:
                    handle.write("\n")
            for line in text.splitlines():
                try:
                    record = json.loads(line)
                except json.JSONDecodeError:
                    continue  # cut short by a kill: that try runs again
                self._take(record)

    def state(self, key: str) -> RoundState:
        """What the store holds of round ``key`` (an empty state for one never tried)."""
        return self.states.get(key, RoundState())

    def _take(self, record: dict[str, Any]) -> RoundState:
        state = self.states.setdefault(record["key"], RoundState())
        state.tries = max(state.tries, int(record["try"]))
        if record["ok"]:
            state.result = result_from_record(record["result"])
            state.reason = "" if state.result.valid else state.result.end
        else:
            state.result = None
            state.reason = record["reason"]
        return state

    def add(self, key: str, point: int, outcome: RoundResult | str) -> RoundState:
        """Record one finished try (a result, or the reason it failed) and sync it to disk.

        Parameters
        ----------
        key : str
            The round (:func:`round_key`).
        point : int
            The sweep configuration it belongs to.
        outcome : RoundResult or str
            Its result, or why it failed.

        Returns
        -------
        RoundState
            The round's state after this try.
        """
        record: dict[str, Any] = {"key": key, "point": point,
                                  "try": self.state(key).tries + 1}
        if isinstance(outcome, RoundResult):
            record.update(ok=True, result=result_record(outcome))
        else:
            record.update(ok=False, reason=outcome)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        with self.path.open("a") as handle:
            handle.write(json.dumps(record) + "\n")
            handle.flush()
            os.fsync(handle.fileno())
        return self._take(record)
