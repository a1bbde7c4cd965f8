# Training suite of the README's tuning (esp tune, issue 15 item 4): the BMW's redesigned ESP on
# the dry ISO 3888-1 double lane change at 100 km/h and the FMVSS 126 sine with dwell (the series
# of amplitudes both ways). Only the ESP variant: the objective reads its runs (esp_cli.tune).
name: tune BMW, training (dry lane change, sine with dwell)
maneuvers: [iso3888_1_100kmh.yaml, swd_fmvss126.yaml]
vehicles: [bmw_530i_e60]
variants: [redesigned]
