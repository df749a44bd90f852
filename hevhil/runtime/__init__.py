"""The node runtime both nodes share: start-up and the summary (`nodes`), their flags
(`node_cli`), the loop's clock (`clock`), the drive cycle, in-line fault plans (`fault_plan`),
the trace of a run and its metrics. Below plant_node and ecu_node; imports no node."""
