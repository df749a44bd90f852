# The paper's open question (its closing "future work"): how do SMC (case II) and
# GP-SMC (case III) hold up against CAN delay and inertia error?
#   delay_ms: one-way delay added to every frame, both directions (PLANT_* to the
#             ECU and ECU_Command to the plant), in whole 2 ms control steps, so the
#             loop's round trip grows by twice it. 0-20 ms.
#   inertia:  J_e and J_m of the PLANT scaled together (the two inertias either side
#             of the clutch), +-30 %; the ECU keeps the nominal vehicle.yaml as its model.
# 6 x 5 points x 2 cases = 60 runs; about 4 minutes on 2 idle cores.
cases: [II, III]
grid:
  delay_ms: [0, 4, 8, 12, 16, 20]
  inertia: [0.7, 0.85, 1.0, 1.15, 1.3]
# The slip starts near 13.4 s; 22 s holds the slip, a slow lock (the mode
# manager's 5 s slip timeout would end at ~19 s) and the 2 s after it that the
# metrics window covers, and skips the 8 s of cruise that add nothing.
duration_s: 22.0
seed: 0
