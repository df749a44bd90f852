# Sensitivity of the three cases to one plant parameter at a time (README, "How far from the
# paper's absolute figures, and why"): the engine inertia J_e, nominal 1.5 kg m^2, over
# 1.0-4.0 kg m^2 (crank and flywheel of a 6-7 L bus diesel, light to heavy flywheel). The ECU
# keeps the nominal vehicle.yaml as its model. 18 s holds the slip and 3 s after the lock.
cases: [I, II, III]
grid:
  J_e: [0.667, 1.0, 2.667]
duration_s: 18.0
