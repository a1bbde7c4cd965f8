# Held-out maneuvers for the tuning on tune_bmw_train_quiet (README, 'Tuning the ESP'): the fishhook,
# the J-turn and the normal-driving maneuvers that suite does not train on; without ESP and with it.
name: tune BMW, held-out (fishhook, J-turn, step steer, slalom, single lane change)
maneuvers: [fishhook_50mph.yaml, j_turn_80kmh.yaml, step_steer_iso7401_3p5mps2.yaml, slalom_60kmh.yaml, single_lane_change_80kmh.yaml]
vehicles: [bmw_530i_e60]
variants: [none, redesigned]
