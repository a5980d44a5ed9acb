"""The wire format of every runtime message (version 1), and a decoder that refuses, never crashes.

Every ZeroMQ message is one frame: a fixed little-endian header, then the payload::

    offset size  field
    0      2     magic     b"OC"
    2      1     version   WIRE_VERSION (1)
    3      1     kind      SAMPLE, TORQUE, DATA (float64 payload); HELLO, CONNECT, READY, STOP,
                           REPORT, FAULT (UTF-8 JSON payload)
    4      2     sender    node index 1..N, 0 for the plant / supervisor
    6      2     message   index of the Plan's message task (DATA); the joint for SAMPLE/TORQUE
    8      8     cycle     control cycle, from 0 (signed 64 bit; -1 for control messages)
    16     8     stamp     time.monotonic_ns() at the sender, just before sending
    24     4     length    payload bytes
    28     -     payload   float64 little-endian scalars (DATA: the Plan's scalars in its order,
                           SAMPLE: q, qd, q_des, qd_des, qdd_des of the node's joint, TORQUE: tau_j)

`decode` checks magic, version, the header's length against the frame, and (when asked) the
kind, the scalar count, the cycle and the message index; each refusal raises `WireError` whose
``reason`` a receiver counts (`REASONS`). The stamp is CLOCK_MONOTONIC, which on Linux is one
clock for every process of the machine, so a receiver subtracts it from its own reading to get
the transit time.
"""

from __future__ import annotations

import json
import struct
import time
from dataclasses import dataclass

__all__ = [
    "WIRE_VERSION",
    "MAGIC",
    "HEADER",
    "KINDS",
    "SAMPLE",
    "TORQUE",
    "DATA",
    "HELLO",
    "CONNECT",
    "READY",
    "STOP",
    "REPORT",
    "FAULT",
    "REASONS",
    "WireError",
    "Message",
    "encode",
    "encode_json",
    "decode",
]

WIRE_VERSION = 1
MAGIC = b"OC"
HEADER = struct.Struct("<2sBBHHqqI")

SAMPLE, TORQUE, DATA, HELLO, CONNECT, READY, STOP, REPORT, FAULT = range(1, 10)
KINDS = {SAMPLE: "sample", TORQUE: "torque", DATA: "data", HELLO: "hello", CONNECT: "connect",
         READY: "ready", STOP: "stop", REPORT: "report", FAULT: "fault"}
_FLOATS = {SAMPLE, TORQUE, DATA}

#: Why a receiver refuses a frame (each counted apart in a node's report).
REASONS = ("short", "magic", "version", "length", "kind", "size", "cycle", "message")


class WireError(ValueError):
    """A frame refused by `decode`; `reason` is one of `REASONS`."""

    def __init__(self, reason: str, text: str) -> None:
        super().__init__(text)
        self.reason = reason


@dataclass(frozen=True)
class Message:
    kind: int
    sender: int
    message: int
    cycle: int
    stamp: int
    payload: bytes

    def scalars(self) -> tuple[float, ...]:
        return struct.unpack(f"<{len(self.payload) // 8}d", self.payload)

    def document(self) -> dict:
        return json.loads(self.payload.decode("utf-8"))


def encode(kind: int, sender: int, message: int, cycle: int, values) -> bytes:
    """A float64 frame (SAMPLE, TORQUE, DATA), stamped now."""
    body = struct.pack(f"<{len(values)}d", *values)
    return HEADER.pack(MAGIC, WIRE_VERSION, kind, sender, message, cycle, time.monotonic_ns(), len(body)) + body


def encode_json(kind: int, sender: int, document, cycle: int = -1) -> bytes:
    """A control frame whose payload is `document` as JSON."""
    body = json.dumps(document, separators=(",", ":")).encode("utf-8")
    return HEADER.pack(MAGIC, WIRE_VERSION, kind, sender, 0, cycle, time.monotonic_ns(), len(body)) + body


def decode(frame: bytes, kind: int | None = None, scalars: int | None = None, cycle: int | None = None,
           message: int | None = None) -> Message:
    """Parse `frame`; refuse it (`WireError`) if it is not version 1 or not what is expected."""
    if len(frame) < HEADER.size:
        raise WireError("short", f"frame of {len(frame)} bytes, shorter than the {HEADER.size}-byte header")
    magic, version, got_kind, sender, got_message, got_cycle, stamp, length = HEADER.unpack_from(frame)
    if magic != MAGIC:
        raise WireError("magic", f"not an opcount frame (magic {magic!r})")
    if version != WIRE_VERSION:
        raise WireError("version", f"wire version {version}, expected {WIRE_VERSION}")
    if length != len(frame) - HEADER.size:
        raise WireError("length", f"header says {length} payload bytes, frame has {len(frame) - HEADER.size}")
    if kind is not None and got_kind != kind:
        raise WireError("kind", f"kind {KINDS.get(got_kind, got_kind)}, expected {KINDS[kind]}")
    if got_kind in _FLOATS and length % 8:
        raise WireError("size", f"{length} payload bytes is not a whole number of float64")
    if scalars is not None and length != 8 * scalars:
        raise WireError("size", f"{length // 8} scalars, expected {scalars}")
    if cycle is not None and got_cycle != cycle:
        raise WireError("cycle", f"cycle {got_cycle}, expected {cycle}")
    if message is not None and got_message != message:
        raise WireError("message", f"message {got_message}, expected {message}")
    return Message(got_kind, sender, got_message, got_cycle, stamp, frame[HEADER.size:])
