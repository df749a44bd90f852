"""CAN I/O: the bus factory and its flags (`bus`), host-local multicast (`multicast_scope`,
`udp_filter`), the bus reader (`inbox`) and the frame log (`recording`). Beside the protocol;
below the node runtime."""
