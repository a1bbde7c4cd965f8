# A second training suite for esp tune (README, 'Tuning the ESP'): the README's training maneuvers plus
# the three sine steers of normal_driving, in which the ESP must stay silent, so that the objective's
# false-activation terms hold the thresholds up; without ESP too (the false activations' reference).
name: tune BMW, training with quiet maneuvers (lane change, sine with dwell, sine steers)
maneuvers: [iso3888_1_100kmh.yaml, swd_fmvss126.yaml, sine_steer_0p5hz_80kmh.yaml, sine_steer_1hz_80kmh.yaml, sine_steer_1p5hz_80kmh.yaml]
vehicles: [bmw_530i_e60]
variants: [none, redesigned]
