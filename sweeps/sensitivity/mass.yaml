# One parameter at a time (see engine_inertia.yaml): the gross mass, nominal 15 t, over the
# 12.5-18 t of an empty to a laden 12 m city bus.
cases: [I, II, III]
grid:
  mass: [0.833, 1.0, 1.2]
duration_s: 18.0
