# Robustness of the variants to the car and the road: ISO 3888-1 at 100 km/h on the BMW with
# the payload (mass +-10 %, yaw inertia with it), the friction (0.6-1.0) and the entry speed
# (normal, 100 +- 3 km/h) drawn 50 times. Sample k is the same car and road for every variant;
# the ESP keeps the nominal car's calibration, as a control unit would.
name: Monte Carlo lane change
maneuvers: [iso3888_1_100kmh.yaml]
vehicles: [bmw_530i_e60]
variants: [none, direct, duisburg, improved, redesigned]
monte_carlo:
  samples: 50
  seed: 2026
  parameters:
    - {parameter: vehicle.masses.mass, distribution: uniform, mode: factor, low: 0.9, high: 1.1}
    - {parameter: vehicle.masses.yaw_inertia, distribution: uniform, mode: factor, low: 0.9, high: 1.1}
    - {parameter: maneuver.road.mu, distribution: uniform, low: 0.6, high: 1.0}
    - {parameter: maneuver.speed, distribution: normal, mean: 100 km/h, std: 3 km/h, clip: [92 km/h, 108 km/h]}
