"""The far end of the transport calibration: ``python -m opcount.runtime.echo CONFIG.json``.

Binds one PULL socket, says where (HELLO) over a PUSH to the calibrating process, then sends
back every DATA frame it reads on a second PUSH, decoded and encoded again as a node does
(`opcount.runtime.wire`), until STOP or a second without frames. Imports only ZeroMQ.
"""

from __future__ import annotations

import json
import sys

import zmq

from . import wire
from .node import _die_with_parent, bind_endpoint

__all__ = ["main"]


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    _die_with_parent()
    with open(argv[0], encoding="utf-8") as fh:
        cfg = json.load(fh)
    ctx = zmq.Context()
    pull, back = ctx.socket(zmq.PULL), ctx.socket(zmq.PUSH)
    for s in (pull, back):
        s.setsockopt(zmq.LINGER, 0)
    try:
        endpoint = bind_endpoint(pull, cfg["transport"], cfg["dir"], "echo")
        back.connect(cfg["back"])
        back.send(wire.encode_json(wire.HELLO, 1, {"node": 1, "endpoint": endpoint}))
        while pull.poll(int(1000 * cfg["timeout"])):
            frame = pull.recv()
            try:
                msg = wire.decode(frame)
            except wire.WireError:
                continue
            if msg.kind == wire.STOP:
                return 0
            back.send(wire.encode(wire.DATA, 1, msg.message, msg.cycle, msg.scalars()))
        return 0
    finally:
        pull.close(0)
        back.close(0)
        ctx.term()


if __name__ == "__main__":
    sys.exit(main())
