# Volkswagen Vanagon / Transporter T3 (1979-1992), rear-engined, rear-wheel drive, 2.1 l flat
# four, 4-speed manual: a high-CoG van. Chassis figures are CommonRoad parameter set 3 ("VW
# Vanagon", DOT data): package commonroad-vehicle-models 3.0.2 (BSD-3-Clause),
# vehiclemodels/parameters/parameters_vehicle3.yaml (its header wrongly says
# "parameters_vehicle1"), citing Althoff & Wuersching, "CommonRoad: Vehicle Models" (2020),
# Table 6. CommonRoad sets T_se = 0 (all engine torque to the rear axle), as on the real van.
# CommonRoad a/b locate the SPRUNG-mass CoG; here they are turned into the total-mass CoG by
# adding the unsprung masses (81.14 kg per axle) as point masses on the axles:
#   x_F = (m_s a + m_ur (a + b)) / m = (1316.61 * 1.15079 + 81.14 * 2.47193) / 1478.90 = 1.1601 m.
# The resulting 53:47 front:rear static split is CommonRoad's, used as given (an empty
# rear-engined van might be expected to be rear-heavy; the DOT test load is not stated).
# Every figure carries its unit and a source; "estimate:" says why a value was chosen where no
# public figure was found; "unconfirmed" marks a usual quoted value that could not be checked.
# The real van had neither ABS nor ESP; both are simulated here as on the other vehicles.
name: Volkswagen Vanagon (T3)
description: Rear-engined, rear-wheel-drive van with a high CoG (0.748 m), 53:47 axle load, 185 R14 C tyres (CommonRoad vehicle 3).

geometry:
  wheelbase: {value: 2.4719 m, source: "CommonRoad set 3: a + b = 1.15079 + 1.32114 m"}
  cg_to_front_axle: {value: 1.1601 m, source: "derived from CommonRoad set 3: sprung-mass CoG a = 1.15079 m moved to the total-mass CoG with the unsprung masses on the axles, (1316.61 x 1.15079 + 81.14 x 2.47193) / 1478.90"}
  cg_to_rear_axle: {value: 1.3118 m, source: "derived from CommonRoad set 3: wheelbase 2.4719 m minus cg_to_front_axle 1.1601 m (sprung-mass b = 1.32114 m)"}
  track_front: {value: 1.574 m, source: "CommonRoad set 3 T_f = 1.574292 m"}
  track_rear: {value: 1.544 m, source: "CommonRoad set 3 T_r = 1.543812 m"}
  cg_height: {value: 0.748 m, source: "CommonRoad set 3 h_cg = 0.747817 m (total mass; sprung-mass h_s = 0.804491 m)"}
  length: {value: 4.569 m, source: "CommonRoad set 3 l = 4.569 m"}
  width: {value: 1.844 m, source: "CommonRoad set 3 w = 1.844 m"}
  height: {value: 1.96 m, source: "estimate: not in CommonRoad; about 1.96 m is the usual quoted height of a standard-roof Vanagon (unconfirmed)"}

masses:
  mass: {value: 1478.9 kg, source: "CommonRoad set 3 m = 1478.90 kg, taken as the simulated total mass as tested (sprung 1316.61 kg + 2 x 81.14 kg unsprung); no driver added"}
  unsprung_mass_front: {value: 81.1 kg, source: "CommonRoad set 3 m_uf = 81.14 kg"}
  unsprung_mass_rear: {value: 81.1 kg, source: "CommonRoad set 3 m_ur = 81.14 kg"}
  yaw_inertia: {value: 2722 kg m^2, source: "derived from CommonRoad set 3: sprung-mass I_z = 2473.12 kg m^2 moved to the total CoG (+0.1) plus the unsprung masses as points on the axles (81.14 x 1.1601^2 + 81.14 x 1.3118^2 = 248.8); J_z / (m l_F l_R) = 1.21"}
  roll_inertia: {value: 480 kg m^2, source: "CommonRoad set 3 I_Phi_s = 479.88 kg m^2 (sprung mass in roll)"}

suspension:
  roll_centre_height_front: {value: 0.08 m, source: "estimate: typical double-wishbone front roll centre 50-100 mm (CommonRoad puts its roll axis on the ground, h_raf = 0, a model simplification)"}
  roll_centre_height_rear: {value: 0.12 m, source: "estimate: typical semi-trailing-arm rear roll centre 100-150 mm (CommonRoad h_rar = 0)"}
  roll_stiffness_front: {value: 75560 N m/rad, source: "derived from CommonRoad set 3: K_sf T_f^2 / 2 - K_tsf = 33577.4 x 1.574292^2 / 2 + 33948.2 (springs and torsion bar only); with these roll centres the roll gradient is 4.3 deg/g (5.0 deg/g with the roll axis on the ground)"}
  roll_stiffness_rear: {value: 54360 N m/rad, source: "derived from CommonRoad set 3: K_sr T_r^2 / 2 - K_tsr = 39125.0 x 1.543812^2 / 2 + 7731.4"}
  roll_damping_front: {value: 2981 N m s/rad, source: "derived from CommonRoad set 3: K_sdf T_f^2 / 2 = 2405.56 x 1.574292^2 / 2 (about 0.27 of critical roll damping together with the rear)"}
  roll_damping_rear: {value: 3301 N m s/rad, source: "derived from CommonRoad set 3: K_sdr T_r^2 / 2 = 2769.73 x 1.543812^2 / 2"}
  pitch_time_constant: {value: 0.10 s, source: "estimate: pitch mode near 1.3-1.6 Hz for a heavier, softer van, taken as a first-order lag of the longitudinal load transfer"}
  lateral_transfer_time_constant: {value: 0.02 s, source: "estimate: lag of the roll-centre (geometric) share of lateral load transfer, short against the roll mode"}

steering:
  ratio: {value: 20.0, source: "estimate: rack and pinion of a van without power assistance, about 4 turns lock to lock; ratio not found"}
  ackermann: {value: 0.5, source: "estimate: partial Ackermann, usual for passenger vehicles"}
  max_steering_wheel_angle: {value: 720 deg, source: "estimate: same plant input limit as the other bundled vehicles (CommonRoad's own limit is +-1.023 rad at the road wheels, a model bound)"}
  # Side-force compliance steer: none. No source gives it for this van, and CommonRoad's model
  # has none: its K_lt (1.223e-5 m/N per tyre) is a LATERAL compliance of tyre, wheel and
  # suspension (the contact patch moves sideways, shifting the wheel load's roll lever in
  # vehicle_dynamics_mb), not a steer angle. Before the CommonRoad tyre the front had an
  # unsourced estimate of 0.3 deg/kN (bench/commonroad_crosscheck.py rebuilds that variant).
  compliance_front: {value: 0 deg/kN, source: "estimate: 0, because no source gives a compliance steer for this van; CommonRoad set 3 has none (its K_lt = 1.223e-5 m/N is a lateral compliance, not a steer angle)"}
  compliance_rear: {value: 0 deg/kN, source: "estimate: 0, because no source gives a compliance steer for this van; CommonRoad set 3 has none"}

tyres:
  # CommonRoad's tyre (the ADAMS handbook tyre of its multi-body model) with its load terms:
  # Project Chrono's copy of the same set (every coefficient CommonRoad gives is equal), plus
  # CommonRoad's combined-slip terms; see the file's header. The file's own LFZO 0.81 is used
  # (F_z0' = 3928.5 N; no override: no source gives another). At this van's mean static wheel
  # load, 3627 N (1478.9 kg x 9.81 / 4), dfz = -0.077 and K_y = 18.06 F_z; CommonRoad's
  # load-linear form has K_y = 21.92 F_z at every load.
  # To select CommonRoad's load-linear form instead (as bench/commonroad_crosscheck.py does for
  # its like-for-like rows): file tyres/pac2002_commonroad.tir with scaling {LFZO: 0.91, LSGKP:
  # 1.098901, LSGAL: 1.098901} (relaxation lengths of the former stand-in at this van's loads).
  # To select the former stand-in: file tyres/mf61_sample_205-60R15.tir (MF 6.1 sample,
  # modelica-3rdparty/ExternData, BSD-2-Clause), inflation_pressure 2.0 bar (its NOMPRES),
  # scaling {LFZO: 0.91} (mean static wheel load 3627 N / its FNOMIN 4000 N), and
  # steering.compliance_front 0.3 deg/kN as it had.
  front: &tyre
    file: {value: tyres/pac2002_chrono_sedan.tir, source: "CommonRoad's tyre with its load terms: Project Chrono data/vehicle/sedan/tire/Sedan_Pac02Tire.tir (BSD-3-Clause, commit 420fac5), the ADAMS handbook set of commonroad-vehicle-models 3.0.2 parameters_tire.yaml (BSD-3-Clause; Althoff & Wuersching, CommonRoad: Vehicle Models, 2020, Tab. 7), whose combined-slip terms it adds; MF 5.2 / PAC2002"}
    size: {value: 185 R14 C, source: "estimate: 185 R14 C, the usual quoted Vanagon tyre size (unconfirmed); the tyre file's size is unconfirmed (Chrono: '245/40 R 18'; its R0 0.344 m fits a 235/60 R16)"}
    rolling_radius: {value: 0.320 m, source: "estimate: 185 R14 C unloaded radius 0.3295 m (0.1778 m rim + 0.82 x 0.185 m = 0.1517 m sidewall, 82 % being the nominal aspect ratio of sizes without one) times 0.97 = 0.3196 m (CommonRoad uses R_w = 0.344 m, the tyre file's R0)"}
    wheel_inertia: {value: 1.7 kg m^2, source: "CommonRoad set 3 I_y_w = 1.7 kg m^2 (CommonRoad's note: internet-forum figure for a 235/65 R17; plausible to somewhat high for a 14-inch steel wheel with a C tyre)"}
    inflation_pressure: {value: 2.0 bar, source: "estimate: not read by an MF 5.2 tyre (no pressure terms); 2.0 bar kept from before; the van's placard value (higher, C tyre) was not found"}
    mu_nominal: {value: 1.0, source: "estimate: the tyre file (peak mu_x 1.1739, mu_y 1.0489 at F_z0', CommonRoad's p_dx1, p_dy1) is taken as measured on a dry road, mu = 1, as CommonRoad takes it"}
  rear: *tyre

brakes:
  torque_gain_front: {value: 21.5 N m/bar, source: "estimate: front axle load at 1 g deceleration m g (l_R + h) / l = 12.09 kN, per wheel 6.04 kN x 0.320 m = 1934 N m, reached at 90 bar (front discs)"}
  torque_gain_rear: {value: 12.1 N m/bar, source: "CommonRoad set 3 T_sb = 0.64: 21.5 x 0.36 / 0.64 = 12.1 N m/bar, so 64 % of the brake torque acts on the front axle. With this high CoG the split is ideal only up to about 0.36 g; beyond that the rear wheels lock first (at about 32 bar at 1 g), as no pressure regulator is modelled"}
  max_pressure: {value: 200 bar, source: "estimate: usual upper bound of passenger-car brake hydraulics"}
  time_constant: {value: 0.03 s, source: "estimate: 20-50 ms hydraulic lag of passenger-car brakes"}
  build_rate: {value: 1200 bar/s, source: "estimate: fast pedal application / ESP pump with precharge"}
  release_rate: {value: 2000 bar/s, source: "estimate: outlet valve fully open"}
  rear_pressure_ratio: {value: 1.0, source: "estimate: full pressure to the rear so that the torque split stays at CommonRoad's T_sb = 0.64"}

abs:
  enabled: true
  min_speed: {value: 5 km/h, source: "estimate: ABS usually switches off below walking speed"}
  dump_slip_ratio: {value: 1.3, source: "estimate: dump once the wheel slip passes the tyre's peak slip by 30 %"}
  reapply_slip_ratio: {value: 0.8, source: "estimate: reapply once the slip has fallen 20 % below the peak slip"}
  dump_fraction: {value: 0.3, source: "estimate: one dump pulse releases about a third of the locking pressure"}
  reapply_rate: {value: 150 bar/s, source: "estimate: pulsed reapply after a dump, slower than the first build"}

powertrain:
  driven_axle: rear
  full_load_torque:
    value: [[800 rpm, 100 N m], [1500 rpm, 135 N m], [2800 rpm, 155 N m], [3500 rpm, 152 N m], [4800 rpm, 139 N m], [5400 rpm, 120 N m]]
    source: "estimate: 2.1 l water-cooled flat four with about 155 N m near 2800 rpm and 70 kW at 4800 rpm; curve shape typical of a low-revving four; peak figures unconfirmed (CommonRoad set 3 has no engine data)"
  drag_torque:
    value: [[800 rpm, 13 N m], [2000 rpm, 15 N m], [4000 rpm, 20 N m], [5400 rpm, 25 N m]]
    source: "estimate: friction mean effective pressure 0.8-1.5 bar of a 2.1 l engine (T = fmep V / 4 pi, 16.7 N m per bar)"
  idle_speed: {value: 850 rpm, source: "estimate: usual idle speed"}
  max_speed: {value: 5400 rpm, source: "estimate: rev limit of a low-revving 2.1 l flat four"}
  engine_inertia: {value: 0.15 kg m^2, source: "estimate: crank, flywheel and clutch of a 2.1 l flat four"}
  gear_ratios: {value: [3.78, 2.06, 1.26, 0.88], source: "estimate: 4-speed manual transaxle; close to the ratios usually quoted for the T3's 4-speed gearbox, not checked against a source"}
  final_drive: {value: 4.57, source: "estimate: gives 30 km/h at 4300 rpm in 1st, 130 km/h at 4330 rpm in 4th and an engine-speed limit of 162 km/h in 4th (drag limits the van near 145-150 km/h; CommonRoad v_max 41.7 m/s = 150 km/h)"}
  efficiency: {value: 0.92, source: "estimate: manual transaxle with integral final drive"}
  upshift_speed: {value: 4000 rpm, source: "estimate: driver shift point for the simulation"}
  downshift_speed: {value: 1500 rpm, source: "estimate: driver shift point for the simulation"}

aerodynamics:
  drag_coefficient: {value: 0.44, source: "estimate: boxy forward-control van; 0.44 is the figure often quoted for the T3 (unconfirmed)"}
  frontal_area: {value: 3.18 m^2, source: "estimate: 0.88 x width x height = 0.88 x 1.844 x 1.96 (a van fills more of its width-height box than a car's 0.83)"}
  air_density: {value: 1.204 kg/m^3, source: "dry air at 20 degC and 1013 hPa"}

resistance:
  rolling_resistance: {value: 0.012, source: "estimate: radial tyre on asphalt, 0.010-0.015"}

esp: {}
