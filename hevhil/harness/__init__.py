"""The harness that wires both nodes: in one process (`simulate`, `link`, `faultlink`) and as
two processes (`runner`, on the process `supervisor`). Above the nodes; no node imports it."""
