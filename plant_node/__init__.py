"""The HEV plant model and its CAN node (the SCALEXIO of the paper's HIL study)."""
