# The paper's future work ("the system delay and parameter sensitivity studies will be
# involved", its Conclusions) as a Monte Carlo study: 10,000 draws of
# the PLANT's parameters (each +-20 % about vehicle.yaml; the ECU keeps the nominal values as
# its model), a one-way CAN delay of 0-20 ms and a frame loss of 0-10 %, under GP-SMC with the
# fuzzy PI (case III). The heat map bins delay against loss and shows each cell's worst point.
#
# What it costs today (pure Python): see docs/real-time-and-benchmarks.md, "Sweeps". Try it
# first with fewer draws: copy this file and set random.n to 100.
cases: [III]
random:
  n: 10000
  seed: 2022
  axes:
    mass: [0.8, 1.2]
    J_e: [0.8, 1.2]
    J_m: [0.8, 1.2]
    clutch_mu: [0.8, 1.2]
    shaft_stiffness: [0.8, 1.2]
    delay_ms: [0, 20]
    loss: [0.0, 0.1]
heatmap: [delay_ms, loss]
# as delay_inertia.yaml: 22 s holds the slip, the lock and the 2 s after it
duration_s: 22.0
seed: 0
