# One parameter at a time (see engine_inertia.yaml): the motor side J_m (rotor and driven
# plate), nominal 0.8 kg m^2, over 0.5-1.2 kg m^2 (95 kW PMSM rotors of city buses).
cases: [I, II, III]
grid:
  J_m: [0.625, 1.0, 1.5]
duration_s: 18.0
