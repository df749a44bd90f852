# In-line faults replayed every lap of a long run (`python -m benchmarks.soak`, or
# `hevhil run --repeat N --faults faults/soak_lap.yaml`): `at` is the time in the lap of
# the shipped 45 s drive cycle. Each node applies the steps for the frames it receives.
steps:
  # 5 s, launching in EV: the plant misses 50 ms of commands, goes to its safe state
  # (torque ramp to 0, clutch open) and resumes.
  - {at: 5.0, for: 0.05, action: drop, message: ECU_Command}
  # 8 s: two commands with a bad CRC, a burst of rejected frames the plant rides through
  # on the held command (shorter than its 6 ms timeout).
  - {at: 8.0, for: 0.004, action: corrupt, message: ECU_Command, what: crc}
  # 25 s, cruising in hybrid: the ECU misses 50 ms of PLANT_Speeds, so it answers nothing;
  # the plant times out, the ECU goes safe on the late data and resumes in HYBRID (clutch
  # still locked), the plant with it.
  - {at: 25.0, for: 0.05, action: drop, message: PLANT_Speeds}
  # 38 s, braking in EV: PLANT_Torques' alive counter jumps; the ECU refuses the data until
  # 3 good frames came (its safe state, a few ms) and resumes in EV.
  - {at: 38.0, for: 0.01, action: corrupt, message: PLANT_Torques, what: counter}
