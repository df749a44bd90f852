"""The bench's diagnostic description, shared by ecu_node's UDS server and hevhil's tester.

What an ODX or CDD file is to a real tester: the ISO-TP CAN IDs, the data identifiers and their
coding (`catalog`), the DTCs derived from the DBC (`dtcs`) and the SecurityAccess seed/key algorithm
with its secret (`security`). The server (ecu_node.diag) and the tester (hevhil.tools.diag) read
both ends from here, so they cannot disagree; neither imports the other.
"""
