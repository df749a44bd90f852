# One parameter at a time (see engine_inertia.yaml): the lining's friction coefficient,
# nominal 0.3, over 0.25-0.35 (organic facings; the fade floor and cold ceiling scale with it).
# The ECU keeps mu0 = 0.3 in its Eq. 3 estimate of the clutch torque, so this is the mu-error
# test of the motor laws: 0.25 is a hot clutch (what mu(T) = mu0 (1 - 0.0015 (T - 40 degC))
# gives near 150 degC), 0.35 a clutch that grips harder than the ECU believes.
cases: [I, II, III]
grid:
  clutch_mu: [0.833, 1.0, 1.167]
duration_s: 18.0
