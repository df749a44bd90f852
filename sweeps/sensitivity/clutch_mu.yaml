# One parameter at a time (see engine_inertia.yaml): the lining's friction coefficient,
# nominal 0.3, over 0.25-0.35 (organic facings; the fade floor and cold ceiling scale with it).
cases: [I, II, III]
grid:
  clutch_mu: [0.833, 1.0, 1.167]
duration_s: 18.0
