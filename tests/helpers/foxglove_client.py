"""A Foxglove WebSocket client for the tests: subscribes to topics and decodes what comes.

It speaks the protocol from the wire up (``websockets``), as Foxglove does: the server's
``advertise`` names each channel's encoding and schema; protobuf messages are decoded with
the advertised ``FileDescriptorSet`` (``protobuf``), JSON ones with ``json``.
"""

from __future__ import annotations

import base64
import contextlib
import json
import struct
import time
from dataclasses import dataclass
from typing import Any

from google.protobuf import descriptor_pb2, descriptor_pool, message_factory
from websockets.sync.client import connect

MESSAGE_DATA = 0x01


@dataclass
class Received:
    topic: str
    log_time_ns: int
    message: Any


def _decoder(channel: dict[str, Any]):
    if channel["encoding"] == "json":
        return lambda data: json.loads(data)
    assert channel["encoding"] == "protobuf", channel
    files = descriptor_pb2.FileDescriptorSet.FromString(base64.b64decode(channel["schema"]))
    pool = descriptor_pool.DescriptorPool()
    pending = list(files.file)
    added: set[str] = set()
    while pending:  # a file goes in after the files it imports
        ready = [f for f in pending if set(f.dependency) <= added]
        assert ready, "schema imports a file it does not hold"
        for f in ready:
            pool.Add(f)
            added.add(f.name)
            pending.remove(f)
    message_class = message_factory.GetMessageClass(
        pool.FindMessageTypeByName(channel["schemaName"]))
    return message_class.FromString


class FoxgloveClient:
    """Connects to ``url`` with the ``foxglove.sdk.v1`` subprotocol and reads the channels."""

    def __init__(self, url: str, timeout_s: float = 10.0) -> None:
        self._stack = contextlib.ExitStack()
        self.ws = self._stack.enter_context(connect(url, subprotocols=["foxglove.sdk.v1"],
                                                    max_size=None, open_timeout=timeout_s))
        self.timeout_s = timeout_s
        self.server_info: dict[str, Any] | None = None
        self.channels: dict[int, dict[str, Any]] = {}
        self.subscriptions: dict[int, int] = {}
        self.decoders: dict[int, Any] = {}

    @property
    def subprotocol(self) -> str | None:
        return self.ws.subprotocol

    def wait_for_topics(self, topics: list[str]) -> None:
        deadline = time.monotonic() + self.timeout_s
        while not set(topics) <= {c["topic"] for c in self.channels.values()}:
            self._handle(self.ws.recv(timeout=max(0.01, deadline - time.monotonic())))

    def subscribe(self, topics: list[str]) -> None:
        self.wait_for_topics(topics)
        wanted = [c for c in self.channels.values() if c["topic"] in topics]
        subscriptions = []
        for channel in wanted:
            sub_id = 100 + channel["id"]
            self.subscriptions[sub_id] = channel["id"]
            self.decoders[channel["id"]] = _decoder(channel)
            subscriptions.append({"id": sub_id, "channelId": channel["id"]})
        self.ws.send(json.dumps({"op": "subscribe", "subscriptions": subscriptions}))

    def receive(self, count: int) -> list[Received]:
        """The next ``count`` messages on the subscribed channels."""
        out: list[Received] = []
        deadline = time.monotonic() + self.timeout_s
        while len(out) < count:
            received = self._handle(self.ws.recv(timeout=max(0.01,
                                                             deadline - time.monotonic())))
            if received is not None:
                out.append(received)
        return out

    def receive_topics(self, topics: set[str]) -> dict[str, Received]:
        """Messages until one of each of ``topics`` came; the latest of each."""
        got: dict[str, Received] = {}
        deadline = time.monotonic() + self.timeout_s
        while not topics <= set(got):
            received = self._handle(self.ws.recv(timeout=max(0.01,
                                                             deadline - time.monotonic())))
            if received is not None:
                got[received.topic] = received
        return got

    def _handle(self, raw: str | bytes) -> Received | None:
        if isinstance(raw, str):
            op = json.loads(raw)
            if op["op"] == "serverInfo":
                self.server_info = op
            elif op["op"] == "advertise":
                self.channels.update({c["id"]: c for c in op["channels"]})
            return None
        if raw[0] != MESSAGE_DATA:
            return None
        sub_id, log_time = struct.unpack_from("<IQ", raw, 1)
        channel_id = self.subscriptions[sub_id]
        return Received(self.channels[channel_id]["topic"], log_time,
                        self.decoders[channel_id](raw[13:]))

    def close(self) -> None:
        self._stack.close()

    def __enter__(self) -> FoxgloveClient:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
