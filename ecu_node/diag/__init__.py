"""The ECU's diagnostics: a UDS server (ISO 14229-1) over ISO-TP (ISO 15765-2).

    server.py       the UDS server core: handle(request, now) -> response, no I/O, no clock
    security.py     SecurityAccess: seeds, keys, attempt counter, lock-out
    fault_memory.py DTC status bytes, snapshots, occurrence counters; report() from the loop
    monitors.py     the node's health figures of a step -> fault_memory reports
    calibration.py  guarded calibration writes, queued until the next control step
    live.py         the values the control loop publishes each step for 0x22
    transport.py    the ISO-TP endpoint (can-isotp over python-can), polled by the loop
    diagnostics.py  all of it built for one node, outliving the ECU logic
    nrc.py          negative response codes

What the tester and the server agree on (CAN IDs, DIDs, DTC codes, the key algorithm) is in
hevhil.protocol.uds, shared by both.
"""
