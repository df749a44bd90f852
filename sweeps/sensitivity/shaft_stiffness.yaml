# One parameter at a time (see engine_inertia.yaml): the drive shaft's stiffness k_s, nominal
# 20 kNm/rad, over 10-40 kNm/rad (public bus driveline models); the first torsional mode
# moves from 1.6 to 3.3 Hz with the clutch open.
cases: [I, II, III]
grid:
  shaft_stiffness: [0.5, 1.0, 2.0]
duration_s: 18.0
