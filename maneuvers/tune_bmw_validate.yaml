# Validation suite of the README's tuning (esp tune, issue 15 item 4): the NHTSA fishhook, the
# J-turn at 80 km/h and the maneuvers of normal_driving (a suite lists maneuver files, so they are
# listed here), on the BMW, without ESP (the false activations' reference) and with the redesigned
# ESP on its sensors (the vehicle file's esp.signals).
name: tune BMW, validation (fishhook, J-turn, normal driving)
maneuvers:
  - fishhook_50mph.yaml
  - j_turn_80kmh.yaml
  - sine_steer_0p5hz_80kmh.yaml
  - sine_steer_1hz_80kmh.yaml
  - sine_steer_1p5hz_80kmh.yaml
  - step_steer_iso7401_3p5mps2.yaml
  - slalom_60kmh.yaml
  - single_lane_change_80kmh.yaml
vehicles: [bmw_530i_e60]
variants: [none, redesigned]
