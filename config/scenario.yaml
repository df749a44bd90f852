# The paper's manoeuvre: a city bus accelerates in electric mode; at
# V_e_max the engine is started and the clutch slips it up to the motor speed
# (the EV -> hybrid transition), then the bus cruises in hybrid mode.

# Length of one run [s]. The paper's plots span about 30 s.
duration_s: 30.0

# Target vehicle speed as [time s, speed km/h] points, linear in between.
# A steady launch at 0.46 m/s^2 (a loaded city bus pulling away) passes
# 20 km/h at 13 s, so the transition falls where the paper's does (slip from
# about 13.6 s); the acceleration holds through the transition, so the only
# disturbance there is the engine and clutch, and ends at 18 s in a cruise.
# A run of duration_s (30 s) ends in that cruise. Beyond it the bus brakes on
# the motor (0.65 m/s^2, about 390 Nm of regeneration), falls below V_e_max
# minus the hysteresis (back to EV: clutch open, engine off) and stops: a run
# longer than the cycle (hevhil run --repeat N, or --duration past 45 s)
# repeats it, EV -> hybrid -> EV each 45 s lap, and so must end at rest.
drive_cycle:
  - [0.0, 0.0]
  - [1.0, 0.0]
  - [13.0, 20.0]
  - [18.0, 28.3]
  - [30.0, 28.3]
  - [42.0, 0.0]
  - [45.0, 0.0]

# Vehicle speed at which the engine is started and the clutch engaged [km/h]
# (the paper's V_e_max).
v_e_max_kmh: 20.0

# Back to EV only below V_e_max minus this [km/h], so the modes don't chatter.
hysteresis_kmh: 3.0

# AMT gear held throughout (third gear: the motor near 1170 r/min at 20 km/h).
gear: 3

# Road slope [%]: flat, as in the paper.
slope_percent: 0.0
