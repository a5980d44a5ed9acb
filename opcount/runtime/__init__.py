"""The runtime stage (after simulation): the distributed controller run for real, one OS process
per node, ZeroMQ messages between neighbours.

wire (the versioned frame format) -> assignment (a Plan projected onto each node) -> library (the
generated C, compiled once) -> node (one controller process) -> supervisor (starts, connects,
reaps) -> loop (the plant's clock: lock-step or real time) -> measure / calibrate (measured beside
the timing model) -> runner (`run_controller`, the Python API of ``opcount run``) -> agents /
agentbuild (the same nodes as generated C programs over libzmq, built by ``make agents``).

Nothing here is imported by ``import opcount``; `opcount.runtime.node` imports only ZeroMQ, cffi
and `opcount.runtime.wire`, so a node process starts without SymPy.
"""
