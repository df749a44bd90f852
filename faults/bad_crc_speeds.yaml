# Frames with a bad E2E CRC on the bus: from 6 s into the run (`hevhil inject --wait-for
# PLANT_Speeds`: t = 0 is the plant's first step), for 0.3 s, an extra copy of each PLANT_Speeds
# with its CRC byte inverted (about 150 frames). The ECU rejects every one and counts it; its
# fault monitors confirm U10B1-83 (PLANT_Speeds: E2E CRC wrong), which a UDS tester reads and
# clears (tests/diag/test_running_bench.py). The good frames keep coming: the run goes on.
steps:
  - {at: 6.0, for: 0.3, action: corrupt, message: PLANT_Speeds, what: crc}
