"""The DBC contract: the protocol object read from the DBC (`dbc`), frame layouts (`layout`),
the one frame pipeline (`codec`), per-message receiver state (`receiver`) and the UDS catalog
(`uds`). Above config; below the node runtime."""
