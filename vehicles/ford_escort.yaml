# Ford Escort, first-generation North American car (1981-1990), front-wheel drive, 1.6 l,
# 4-speed manual. Chassis figures are CommonRoad parameter set 1 ("Ford Escort", DOT data):
# package commonroad-vehicle-models 3.0.2 (BSD-3-Clause), vehiclemodels/parameters/
# parameters_vehicle1.yaml, citing Althoff & Wuersching, "CommonRoad: Vehicle Models" (2020),
# Table 6. Width 1.674 m and wheelbase 2.393 m match the 1981-90 US Escort (65.9 in, 94.2 in).
# CommonRoad a/b locate the SPRUNG-mass CoG; here they are turned into the total-mass CoG by
# adding the unsprung masses (65.67 kg per axle) as point masses on the axles:
#   x_F = (m_s a + m_ur (a + b)) / m = (1094.54 * 0.88392 + 65.67 * 2.39268) / 1225.89 = 0.9174 m.
# Every figure carries its unit and a source; "estimate:" says why a value was chosen where no
# public figure was found; "unconfirmed" marks a usual quoted value that could not be checked.
# The real car had neither ABS nor ESP; both are simulated here as on the other vehicles.
name: Ford Escort (1981-90, North America)
description: Front-wheel-drive compact hatchback, 62:38 axle load, 165/80 R13 tyres (CommonRoad vehicle 1).

geometry:
  wheelbase: {value: 2.3927 m, source: "CommonRoad set 1: a + b = 0.88392 + 1.50876 m (94.2 in, the first-generation US Escort wheelbase)"}
  cg_to_front_axle: {value: 0.9174 m, source: "derived from CommonRoad set 1: sprung-mass CoG a = 0.88392 m moved to the total-mass CoG with the unsprung masses on the axles, (1094.54 x 0.88392 + 65.67 x 2.39268) / 1225.89"}
  cg_to_rear_axle: {value: 1.4753 m, source: "derived from CommonRoad set 1: wheelbase 2.3927 m minus cg_to_front_axle 0.9174 m (sprung-mass b = 1.50876 m)"}
  track_front: {value: 1.390 m, source: "CommonRoad set 1 T_f = 1.389888 m"}
  track_rear: {value: 1.423 m, source: "CommonRoad set 1 T_r = 1.423416 m"}
  cg_height: {value: 0.558 m, source: "CommonRoad set 1 h_cg = 0.557784 m (total mass; sprung-mass h_s = 0.59436 m)"}
  length: {value: 4.298 m, source: "CommonRoad set 1 l = 4.298 m"}
  width: {value: 1.674 m, source: "CommonRoad set 1 w = 1.674 m (65.9 in)"}
  height: {value: 1.35 m, source: "estimate: not in CommonRoad; a first-generation Escort hatchback stands about 1.35 m (unconfirmed)"}

masses:
  mass: {value: 1225.9 kg, source: "CommonRoad set 1 m = 1225.89 kg, taken as the simulated total mass as tested (sprung 1094.54 kg + 2 x 65.67 kg unsprung); no driver added"}
  unsprung_mass_front: {value: 65.7 kg, source: "CommonRoad set 1 m_uf = 65.67 kg"}
  unsprung_mass_rear: {value: 65.7 kg, source: "CommonRoad set 1 m_ur = 65.67 kg"}
  yaw_inertia: {value: 1738 kg m^2, source: "derived from CommonRoad set 1: sprung-mass I_z = 1538.85 kg m^2 moved to the total CoG (+1.2) plus the unsprung masses as points on the axles (65.67 x 0.9174^2 + 65.67 x 1.4753^2 = 198.2); J_z / (m l_F l_R) = 1.05"}
  roll_inertia: {value: 244 kg m^2, source: "CommonRoad set 1 I_Phi_s = 244.05 kg m^2 (sprung mass in roll)"}

suspension:
  roll_centre_height_front: {value: 0.06 m, source: "estimate: typical McPherson strut front roll centre 50-100 mm (CommonRoad puts its roll axis on the ground, h_raf = 0, a model simplification)"}
  roll_centre_height_rear: {value: 0.10 m, source: "estimate: typical independent strut-type rear roll centre near 100 mm (CommonRoad h_rar = 0)"}
  roll_stiffness_front: {value: 34030 N m/rad, source: "derived from CommonRoad set 1: K_sf T_f^2 / 2 - K_tsf = 21898.3 x 1.389888^2 / 2 + 12880.3 (springs and torsion bar only); with these roll centres the roll gradient is 6.3 deg/g (7.3 deg/g with the roll axis on the ground)"}
  roll_stiffness_rear: {value: 22180 N m/rad, source: "derived from CommonRoad set 1: K_sr T_r^2 / 2 - K_tsr = 21898.3 x 1.423416^2 / 2 - 0"}
  roll_damping_front: {value: 1410 N m s/rad, source: "derived from CommonRoad set 1: K_sdf T_f^2 / 2 = 1459.39 x 1.389888^2 / 2 (about 0.28 of critical roll damping together with the rear)"}
  roll_damping_rear: {value: 1478 N m s/rad, source: "derived from CommonRoad set 1: K_sdr T_r^2 / 2 = 1459.39 x 1.423416^2 / 2"}
  pitch_time_constant: {value: 0.08 s, source: "estimate: pitch mode near 1.5-2 Hz, taken as a first-order lag of the longitudinal load transfer"}
  lateral_transfer_time_constant: {value: 0.02 s, source: "estimate: lag of the roll-centre (geometric) share of lateral load transfer, short against the roll mode"}

steering:
  ratio: {value: 20.0, source: "estimate: manual rack of a small 1980s car, about 3.5-4 turns lock to lock; ratio not found"}
  ackermann: {value: 0.5, source: "estimate: partial Ackermann, usual for passenger cars"}
  max_steering_wheel_angle: {value: 720 deg, source: "estimate: same plant input limit as the other bundled vehicles (CommonRoad's own limit is +-0.91 rad at the road wheels, a model bound)"}
  # Side-force compliance steer: none. No source gives it for this car, and CommonRoad's model
  # has none: its K_lt (1.028e-5 m/N per tyre) is a LATERAL compliance of tyre, wheel and
  # suspension (the contact patch moves sideways, shifting the wheel load's roll lever in
  # vehicle_dynamics_mb), not a steer angle. Before the CommonRoad tyre the front had an
  # unsourced estimate of 0.25 deg/kN (bench/commonroad_crosscheck.py rebuilds that variant).
  compliance_front: {value: 0 deg/kN, source: "estimate: 0, because no source gives a compliance steer for this car; CommonRoad set 1 has none (its K_lt = 1.028e-5 m/N is a lateral compliance, not a steer angle)"}
  compliance_rear: {value: 0 deg/kN, source: "estimate: 0, because no source gives a compliance steer for this car; CommonRoad set 1 has none"}

tyres:
  # CommonRoad's tyre (the ADAMS handbook tyre of its multi-body model) with its load terms:
  # Project Chrono's copy of the same set (every coefficient CommonRoad gives is equal), plus
  # CommonRoad's combined-slip terms; see the file's header. The file's own LFZO 0.81 is used
  # (F_z0' = 3928.5 N; no override: no source gives another). At this car's mean static wheel
  # load, 3006 N (1225.9 kg x 9.81 / 4), dfz = -0.235 and K_y = 19.11 F_z; CommonRoad's
  # load-linear form has K_y = 21.92 F_z at every load.
  # To select CommonRoad's load-linear form instead (as bench/commonroad_crosscheck.py does for
  # its like-for-like rows): file tyres/pac2002_commonroad.tir with scaling {LFZO: 0.75, LSGKP:
  # 1.333333, LSGAL: 1.333333} (relaxation lengths of the former stand-in at this car's loads).
  # To select the former stand-in: file tyres/mf61_sample_205-60R15.tir (MF 6.1 sample,
  # modelica-3rdparty/ExternData, BSD-2-Clause), inflation_pressure 2.0 bar (its NOMPRES),
  # scaling {LFZO: 0.75} (mean static wheel load 3006 N / its FNOMIN 4000 N), and
  # steering.compliance_front 0.25 deg/kN as it had.
  front: &tyre
    file: {value: tyres/pac2002_chrono_sedan.tir, source: "CommonRoad's tyre with its load terms: Project Chrono data/vehicle/sedan/tire/Sedan_Pac02Tire.tir (BSD-3-Clause, commit 420fac5), the ADAMS handbook set of commonroad-vehicle-models 3.0.2 parameters_tire.yaml (BSD-3-Clause; Althoff & Wuersching, CommonRoad: Vehicle Models, 2020, Tab. 7), whose combined-slip terms it adds; MF 5.2 / PAC2002"}
    size: {value: 165/80 R13, source: "estimate: P165/80 R13, the usual quoted base tyre of the first-generation US Escort (unconfirmed); the tyre file's size is unconfirmed (Chrono: '245/40 R 18'; its R0 0.344 m fits a 235/60 R16)"}
    rolling_radius: {value: 0.288 m, source: "estimate: 165/80 R13 unloaded radius 0.2971 m (0.1651 m rim + 0.80 x 0.165 m = 0.1320 m sidewall) times 0.97 = 0.2882 m (CommonRoad uses R_w = 0.344 m, the tyre file's R0)"}
    wheel_inertia: {value: 1.7 kg m^2, source: "CommonRoad set 1 I_y_w = 1.7 kg m^2 (CommonRoad's note: internet-forum figure for a 235/65 R17, so likely high for a 13-inch steel wheel, where 0.7-1.0 kg m^2 would be usual)"}
    inflation_pressure: {value: 2.0 bar, source: "estimate: not read by an MF 5.2 tyre (no pressure terms); 2.0 bar, a usual passenger-car pressure; the Escort placard value was not found"}
    mu_nominal: {value: 1.0, source: "estimate: the tyre file (peak mu_x 1.1739, mu_y 1.0489 at F_z0', CommonRoad's p_dx1, p_dy1) is taken as measured on a dry road, mu = 1, as CommonRoad takes it"}
  rear: *tyre

brakes:
  torque_gain_front: {value: 16.4 N m/bar, source: "estimate: front axle load at 1 g deceleration m g (l_R + h) / l = 10.22 kN, per wheel 5.11 kN x 0.288 m = 1472 N m, reached at 90 bar (a 54 mm caliper piston, pad mu 0.38, 0.10 m effective radius gives about 17 N m/bar)"}
  torque_gain_rear: {value: 5.2 N m/bar, source: "CommonRoad set 1 T_sb = 0.76: 16.4 x 0.24 / 0.76 = 5.2 N m/bar, so 76 % of the brake torque acts on the front axle. This split is ideal only up to about 0.6 g; beyond that the rear wheels lock first (at about 50 bar at 1 g), as no proportioning valve is modelled"}
  max_pressure: {value: 200 bar, source: "estimate: usual upper bound of passenger-car brake hydraulics"}
  time_constant: {value: 0.03 s, source: "estimate: 20-50 ms hydraulic lag of passenger-car brakes"}
  build_rate: {value: 1200 bar/s, source: "estimate: fast pedal application / ESP pump with precharge"}
  release_rate: {value: 2000 bar/s, source: "estimate: outlet valve fully open"}
  rear_pressure_ratio: {value: 1.0, source: "estimate: full pressure to the rear so that the torque split stays at CommonRoad's T_sb = 0.76"}

abs:
  enabled: true
  min_speed: {value: 5 km/h, source: "estimate: ABS usually switches off below walking speed"}
  dump_slip_ratio: {value: 1.3, source: "estimate: dump once the wheel slip passes the tyre's peak slip by 30 %"}
  reapply_slip_ratio: {value: 0.8, source: "estimate: reapply once the slip has fallen 20 % below the peak slip"}
  dump_fraction: {value: 0.3, source: "estimate: one dump pulse releases about a third of the locking pressure"}
  reapply_rate: {value: 150 bar/s, source: "estimate: pulsed reapply after a dump, slower than the first build"}

powertrain:
  driven_axle: front
  full_load_torque:
    value: [[800 rpm, 70 N m], [1500 rpm, 95 N m], [2500 rpm, 110 N m], [3000 rpm, 115 N m], [4000 rpm, 112 N m], [5200 rpm, 96 N m], [6000 rpm, 82 N m]]
    source: "estimate: 1.6 l four (CVH) with about 115 N m near 3000 rpm and 52 kW at 5200 rpm; curve shape typical of a carburetted four; peak figures unconfirmed (CommonRoad set 1 has T_se = 1, front-wheel drive, but no engine data)"
  drag_torque:
    value: [[800 rpm, 9 N m], [2000 rpm, 11 N m], [4000 rpm, 15 N m], [6000 rpm, 20 N m]]
    source: "estimate: friction mean effective pressure 0.7-1.6 bar of a 1.6 l engine (T = fmep V / 4 pi, 12.7 N m per bar)"
  idle_speed: {value: 800 rpm, source: "estimate: usual idle speed"}
  max_speed: {value: 6000 rpm, source: "estimate: rev limit of a 1980s 1.6 l four"}
  engine_inertia: {value: 0.10 kg m^2, source: "estimate: crank, flywheel and clutch of a 1.6 l four"}
  gear_ratios: {value: [3.58, 2.05, 1.36, 0.95], source: "estimate: 4-speed manual transaxle with ratios typical of small FWD Fords of the period; not checked against a source"}
  final_drive: {value: 3.59, source: "estimate: gives 30 km/h at 3550 rpm in 1st, 130 km/h at 4080 rpm in 4th and an engine-speed limit of 191 km/h in 4th (drag limits the car near 160 km/h; CommonRoad v_max 45.8 m/s = 165 km/h)"}
  efficiency: {value: 0.92, source: "estimate: manual transaxle with integral final drive"}
  upshift_speed: {value: 4500 rpm, source: "estimate: driver shift point for the simulation"}
  downshift_speed: {value: 1500 rpm, source: "estimate: driver shift point for the simulation"}

aerodynamics:
  drag_coefficient: {value: 0.40, source: "estimate: typical of early-1980s compact hatchbacks (0.38-0.42); no Escort figure found"}
  frontal_area: {value: 1.88 m^2, source: "estimate: 0.83 x width x height = 0.83 x 1.674 x 1.35"}
  air_density: {value: 1.204 kg/m^3, source: "dry air at 20 degC and 1013 hPa"}

resistance:
  rolling_resistance: {value: 0.012, source: "estimate: passenger-car tyre on asphalt, 0.010-0.015"}

esp: {}
