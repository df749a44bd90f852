# ECU gains and transition settings (ecu_node). Plant parameters live in vehicle.yaml and are
# fixed before these are tuned. Units follow the key names or the comment; SI inside the ECU.
# The paper: "A Novel Coordinated Control Strategy for Parallel Hybrid Electric Vehicles during
# Clutch Slipping Process", Applied Sciences 2022, 12(16), 8317 (Eq. 12-24, Tables 2-4).
# J_eq (vehicle, wheels and motor reflected to the motor shaft) = 0.8 + 3820/11.025^2 = 32.2 kg m^2.
# The driveline's first torsional mode: 2.3 Hz with the clutch open, 1.4 Hz locked.

driver:                       # PI on the vehicle speed error + road-load and inertia feedforward
  kp: 6000.0                  # Nm s/m at the wheels: speed-loop crossover 0.8 rad/s (0.13 Hz),
                              # a tenth of the locked mode. Loop margins through the soft shaft,
                              # with the pedal lag: open 63 deg / 15x, locked 60 deg / 7.8x (at
                              # 15000 and no lag the locked loop had a gain margin of 0.84: the
                              # ringing that grew without active damping).
  ki: 1500.0                  # Nm/m: integral corner at 0.25 rad/s, below the crossover.
  integral_limit_m: 2.0       # m: a driver does not "remember" more than a couple of metres lag.
  accel_filter_s: 0.5         # s: eases the feedforward through the cycle's kinks.
  pedal_lag_s: 0.2            # s: from intent to torque demand (a foot on a pedal); rolls the
                              # loop off at the torsional modes (halves the gain at 1.4 Hz).

anti_jerk:                    # active damping on the shaft twist rate w_m - i w_w: NOT the paper's.
  gain_nm_s_per_rad: 0.0      # Nm s/rad: 0 = off (the default: the paper has no such function).
                              # 15 gives a damping ratio of ~0.5 of the open motor-side mode; its
                              # effect is reported on its own in the README.
  filter_s: 0.005             # s: smooths the 0.05 km/h VehicleSpeed steps.

ems:                          # torque split (torques at the motor shaft), from the engagement on
  engine_share: 0.8           # -: the engine carries most of the demand, the motor trims (the
                              # paper's motor settles near 100 Nm after the lock).
  engine_torque_limit_nm: 600.0  # Nm: top of the engine's efficient band (75 % of 800 Nm).
  engine_rate_nm_per_s: 100.0 # Nm/s: the engine's share (about 300 Nm) built up over about 3 s,
                              # the paper's "gradual increase in engine torque". At 200 Nm/s the
                              # uncoordinated engine's torque outgrows this clutch ramp's capacity
                              # before the plates meet in case II and the engine flares to its
                              # governor (measured: no lock within the 5 s slip timeout).

mode:                         # mode manager (EV -> start -> settle -> slip -> lock -> hybrid)
  idle_rpm: 750.0             # r/min: idle speed the starter and idle governor aim at.
  started_fraction: 0.9       # -: engine counts as running at 90 % of idle (675 r/min).
  start_timeout_s: 3.0        # s: a diesel that has not started in 3 s of cranking is aborted.
  sync_time_s: 0.2            # s: the engine settles at idle on its governor, clutch still open.
  slip_timeout_s: 5.0         # s: 2.5x the paper's 2.07 s case I slip; then abort to EV.
  lock_confirm_s: 0.05        # s: the clutch must hold locked this long before the ECU hands
                              # over (plates that touch and break away at once have not locked).
  lock_blend_s: 0.3           # s: motor torque blended from the slip law to the EMS (no step).
  retry_delay_s: 5.0          # s: wait after an aborted transition before trying again.

idle:                         # engine idle-speed PI (cranking and settling, all cases alike)
  kp: 15.0                    # Nm s/rad: ~10 rad/s bandwidth on J_e = 1.5 kg m^2.
  ki: 45.0                    # Nm/rad: integral corner at 3 rad/s.
  integral_limit_rad: 5.0     # rad: bounds the integral wound up while cranking.
  torque_max_nm: 200.0        # Nm: idle governor authority, so the engine does not flare.

clutch:                       # clamp-force schedule, the same fixed ramp in every case
  kiss_force_n: 300.0         # N: lining contact, ~31 Nm capacity (0.3 x 0.172 m x 2 faces).
  ramp_rate_n_per_s: 1000.0   # N/s: +103 Nm/s of capacity. Chosen so the uncoordinated case I
                              # engages in about a second (measured 1.03 s), inside the 1-2 s of
                              # the paper's 2.07 s; at 2500 N/s case I locked after 0.54 s.
  lock_rate_n_per_s: 30000.0  # N/s: to the full 15 kN clamp in 0.5 s once locked.

surface:                      # Eq. 12-14, shared by case II's SMC and case III's GP-SMC
  k: 1.0                      # -: the surface's slope. M0 = k (x(0) - x_d(0)) cancels k from the
                              # Lagrange term of Eq. 13, so k only scales S: 1 reads S, sigma in rad/s.
  alpha_per_s: 3.33           # 1/s: the Lagrange term's decay; the motor leaves the speed it had
                              # at the slip start and merges into the drive cycle's with a 0.3 s
                              # time constant, far below the 14.5 rad/s open torsional mode.
  chi_nm: 150.0               # Nm: switching gain. It must exceed the torque the law does not
                              # model: the clutch torque's jump at lock-up (about 100-150 Nm),
                              # which reaches the law one loop delay late.
  sigma_rad_s: 1.0            # rad/s: boundary layer of theta(s) = s/(|s|+sigma). Near s = 0 the
                              # law is a speed feedback of chi/sigma = 150 Nm s/rad at the motor:
                              # 45 deg phase margin and a 5.6x gain margin on the two-mass
                              # driveline (clutch slipping) with the 5 ms motor lag and the 2 ms
                              # sampling; chi/sigma = 300 left 27 deg.

gp_smc:                       # Eq. 16-19: the compliant-shaft model and the group-preserving RK4
  horizon_s: 0.007            # s: the step h: one CAN control period (2 ms) plus the motor's
                              # 5 ms lag (vehicle.yaml), the time a torque asked for now needs.
  rate_filter_s: 0.02         # s: low-pass on the clutch torque's rate (0.5 Nm steps every 2 ms).

fuzzy_pi:                     # Case III engine speed, Eq. 20-24 (Tables 2 and 3)
  kp_min: 2.0                 # Nm s/rad: K_p_min of Eq. 22 ...
  kp_max: 10.0                # ... K_p_max: loop crossover K_p / J_e between 1.3 and 6.7 rad/s,
                              # below the engine's 10 rad/s torque lag, so the approach to the
                              # driven plate's speed does not overshoot.
  ki_min: 0.0                 # Nm/rad: K_i_min of Eq. 23: Table 3 gives NB where the engine is
                              # far below its target, so the 420 r/min gap winds nothing up ...
  ki_max: 20.0                # ... K_i_max: an integral corner K_i / K_p up to 2 rad/s.
  e_full_scale_rad_s: 30.0    # rad/s: error at the universe's edge (PB); the slip starts with a
                              # gap of about 45 rad/s (1170 - 750 r/min).
  de_full_scale_rad_s2: 300.0 # rad/s^2: error rate at PB, about the engine's acceleration under
                              # its PI at full error (10 x 45 / 1.5).
  de_filter_s: 0.01           # s: low-pass on the error rate (0.25 r/min speed steps at 2 ms).
  integral_limit_rad: 2.0     # rad: bound on the error integral: 2 x K_i_max = 40 Nm carries the
                              # engine's own acceleration along the driven plate (1.5 x 10 rad/s^2
                              # = 15 Nm) with margin. A larger bound lets what Table 3's non-zero
                              # K_i integrates over the approach come out as overshoot (without a
                              # clutch, on a 0.1 s engine lag: 5 rad -> 7 rad/s, 2 rad -> 1.9).
