"""CAN I/O: the bus factory and its flags (`bus`), host-local multicast (`multicast_scope`,
`udp_filter`), the bus reader (`inbox`) and the frame log (`recording`, and `mdf` for ASAM MDF 4
files). Beside the protocol;
below the node runtime."""
