# The parallel-HEV city bus of the plant model (plant_node). Every value is fixed
# here from public sources or stated reasoning, before any controller is tuned;
# nobody tunes these later to flatter a controller. Units are SI unless the key
# name says otherwise (*_rpm in r/min, *_degc in degC).
# "docs" = docs/vehicle.md: the ranges used in public models of the bus of the
# paper (Appl. Sci. 2022, 12(16), 8317, Table 1: a 12 m city bus).

vehicle:
  mass: 15000.0               # kg. docs: 15 t, inside the 12.5-18 t of a laden 12 m bus.
  wheel_radius: 0.5           # m. docs; dynamic radius of a 275/70 R22.5 bus tyre (~0.48-0.5 m).
  wheel_inertia: 70.0         # kg m^2. docs: about 70 for six bus wheels with hubs and drums.
  rotating_mass_factor: 1.0   # delta, -. 1: engine, motor and wheel inertias are modelled as
                              # their own states, so delta must not count them a second time.
  gravity: 9.81               # m/s^2.

road:
  rolling_coefficient: 0.008  # f_r, -. docs range 0.006-0.009 (truck tyres on asphalt); mid value.
  drag_area: 4.5              # C_D*A, m^2. docs range 4.2-5 (C_D ~0.65 x 7 m^2 frontal area).
  rolling_smoothing_speed: 0.05  # m/s. Rolling resistance is f_r m g tanh(v / this): it vanishes at
                              # standstill so it never pushes the bus backwards; 0.05 m/s keeps the
                              # stiffness m g f_r r_w^2 / v_s far below what 1 ms RK4 handles.

engine:
  inertia: 1.5                # J_e, kg m^2. docs: crank, flywheel and clutch driving plate.
  max_torque: 800.0           # Nm. The paper's Table 1.
  max_power: 162000.0         # W. The paper's Table 1 (162 kW, a 220 PS class 6-7 L six).
  time_constant: 0.1          # s. First-order torque lag of a turbo diesel (fuel + air path), the
                              # value docs gives (~0.1 s). A fuel cut is immediate.
  firing_speed_rpm: 300.0     # r/min. Injection is enabled above this (cranking is 150-250 r/min).
  governor_speed_rpm: 2700.0  # r/min. High-idle governor: full-load torque falls to zero here ...
  governor_droop_rpm: 200.0   # r/min. ... linearly from 2500 r/min (rated speed of such a diesel),
                              # so a free-revving engine never runs away.
  friction_c0: 45.0           # Nm. Friction T_f = c0 + c1 w: heavy-duty diesel FMEP about 1.0 bar
  friction_c1: 0.14           # Nm s/rad. at idle, 1.6 bar at rated speed (Heywood, ICE Fundamentals,
                              # ch. 13 magnitudes), T_f = fmep V_d / (4 pi) with V_d = 6.5 L:
                              # 52 Nm at 750 r/min, 82 Nm at 2500 r/min.
  friction_smoothing_speed: 1.0  # rad/s. T_f is scaled by tanh(w / this) so friction only brakes
                              # and never drives a stopped engine backwards.

starter:
  stall_torque: 250.0         # Nm at the crank (pinion ratio included). docs: 200-300 Nm.
  knee_speed_rpm: 500.0       # r/min. Full torque up to here, then falling linearly ...
  cutoff_speed_rpm: 800.0     # r/min. ... to zero just above the 700-750 r/min idle, so the
                              # starter alone settles the engine near idle against its friction.

motor:
  inertia: 0.8                # J_m, kg m^2. docs: rotor plus clutch driven plate.
  max_torque: 850.0           # Nm. The paper's Table 1.
  max_power: 95000.0          # W. The paper's Table 1; base speed 95 kW / 850 Nm = 1067 r/min.
  time_constant: 0.005        # s. PMSM torque response (current loop + inverter), a few ms;
                              # the 5-10 ms of docs, fast end.

clutch:
  outer_radius: 0.215         # R, m. 430 mm single dry plate of a bus (docs 0.2-0.215).
  inner_radius: 0.12          # r, m. docs 0.12-0.13; R_eff = 2/3 (R^3-r^3)/(R^2-r^2) = 0.172 m.
  friction_surfaces: 2        # N_c, -. Single plate, two faces.
  mu0: 0.3                    # -. Organic facing, docs 0.25-0.35, mid value, at the reference
                              # temperature below. Capacity at full clamp: 0.3*15 kN*0.172*2
                              # = 1550 Nm, a 1.9 reserve over the 800 Nm engine.
  static_ratio: 1.0           # mu_static / mu_kinetic, -. The paper's Eq. 3 has one mu; > 1 would
                              # add stick-slip hysteresis for studies.
  max_force: 15000.0          # N. docs: clamp force up to about 15 kN (diaphragm spring).
  force_time_constant: 0.025  # s. Clutch actuator (pneumatic/electro-hydraulic) first-order lag,
                              # the 20-30 ms of docs.
  open_force: 20.0            # N. Below this normal force the clutch is UNLOCKED (T_c = 0).
  lock_slip_tol: 0.01         # rad/s. Slip small enough to count as "speeds met" at a step start
                              # (0.1 r/min); crossings inside a step are located exactly.

thermal:
  enabled: true               # false: mu stays mu0 (temperature is still computed).
  heat_capacity: 3700.0       # C_th, J/K. The surface layers of flywheel and pressure plate that
                              # heat within a few seconds of slip: ~8 kg of cast iron x 460 J/(kg K).
  cooling: 10.0               # h, W/K. Convection in the bell housing: a time constant of ~6 min.
  ambient_degc: 40.0          # degC. Bell-housing air next to a warm engine.
  reference_degc: 40.0        # degC. Temperature at which mu = mu0.
  mu_temp_coeff: 0.0015       # k_mu, 1/K. mu = mu0 (1 - k_mu (T - T_ref)): organic facings lose
                              # about a third of mu between 100 and 300 degC.
  mu_min: 0.15                # -. mu is clipped to [mu_min, mu_max] (fade floor, cold ceiling).
  mu_max: 0.4

ripple:
  enabled: true               # false: smooth mean combustion torque.
  amplitude: 0.3              # -, share of the mean combustion torque. A chosen, moderate order-3
                              # gas-torque share after the flywheel; at 750 r/min it is a 37.5 Hz
                              # excitation far above the 1-3 Hz driveline modes.
  pulses_per_rev: 3           # -. 6 cylinders, 4 strokes: 6/2 firings per crank revolution.

gearbox:
  gear: 3                     # -. The AMT gear held throughout (scenario: third gear).
  ratio: 2.26                 # i_g, -. The paper's Table 1, third gear (6.71, 3.77, 2.26, ...).
                              # With i_0 = 4.9 the motor turns near 1170 r/min at 20 km/h
                              # (docs/vehicle.md): 20/3.6/0.5 * 4.9 * 2.26 = 123.0 rad/s
                              # = 1175 r/min. Lossless.
  final_drive: 4.9            # i_0, -. docs/vehicle.md: about 4.9.

shaft:
  stiffness: 20000.0          # k_s, Nm/rad. docs 10-40 kNm/rad, geometric middle. With the clutch
                              # open: sqrt(k_s (1/(J_m i^2) + 1/(J_w + m r_w^2))) = 14.5 rad/s
                              # (2.3 Hz); locked: 1.4 Hz. docs: first mode near 2-3 Hz.
  damping: 300.0              # b_s, Nm s/rad. docs: about 300 (damping ratio ~0.11 open).
