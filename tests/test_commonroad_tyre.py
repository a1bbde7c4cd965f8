"""CommonRoad's tyre in two MF 5.2 files, and the Escort and Vanagon against CommonRoad's
multi-body model like for like.

1. vehicles/tyres/pac2002_commonroad.tir (CommonRoad's load-linear form, the like-for-like tyre)
against CommonRoad's own tyre functions. Peer model: commonroad-vehicle-models
(vehiclemodels.utils.tire_model, the tyre of vehicle_dynamics_mb; coefficients
vehiclemodels/parameters/parameters_tire.yaml), imported, at zero camber, all scaling factors 1.
Ours: esp_cli.vehicle.tyre.mf_forces on each car's like-for-like tyre as its plant loads it
(bench/commonroad_crosscheck.py's our_plant: the vehicle file with this tyre and the car's LFZO,
LSGKP, LSGAL -> plant.tyre_f), left-hand wheel (side +1) unless stated, no friction-ellipse
clamp (CommonRoad has none). Slip conventions: ours kappa (ISO, < 0 braking) is CommonRoad's -s
(s = 1 - R omega / v); the slip angle is the same in both (the file's header has the
term-by-term mapping).

2. vehicles/tyres/pac2002_chrono_sedan.tir (the same ADAMS tyre with its load terms, Project
Chrono's copy; the bundled cars' tyre) against closed forms of the MF 5.2 pure-slip equations
written out below (MF-Tyre 5.2 equation manual / MSC Adams PAC2002, zero camber, all lambda =
1 but the file's LFZO), evaluated from the file's coefficients as read_tir returns them; its
P*1 and R* coefficients against CommonRoad's (vehiclemodels' parameter object, not the file);
its combined slip against CommonRoad's combined-slip functions fed with its own pure-slip
forces and mu_y (CommonRoad's R* have no load terms, so its weights hold at every load).

Tolerances:
- 1e-6 relative (floor 1e-6 N) where the formulas agree exactly: F_x pure and combined with the
  vertical shift S_vx placed as MF places it (outside the sine); F_y pure and combined against
  CommonRoad's formula with K_y = p_ky1 F_z / (1 + x^2), x = F_z / (PKY2 F_z0), the closed form
  of the file's PKY1 F_z0 sin(2 atan x) with PKY1 = p_ky1 PKY2 / 2 (our atan/sin are within
  2 ulp of libm; what remains is rounding, ~1e-13). The same for the full file's closed forms.
- F_y against CommonRoad's unmodified K_y = p_ky1 F_z: the residual x^2 / (1 + x^2) <= 6.3e-6 at
  6 kN on the Escort (F_z0 3000 N); 1e-5 relative.
- F_x against CommonRoad's own value (S_vx INSIDE its sine): the difference is the closed form
  D_x (sin(theta + S_vx) - sin(theta)) - S_vx, checked to 1e-6 relative of D_x; it is -165 N at
  4 kN at theta = 0 (kappa = -PHX1).
- Slopes by central differences (h = 1e-6 rad): truncation O(h^2 B^2) < 1e-9, rounding ~1e-10
  relative of K; 1e-6 relative.
- The peak D_y from a scan of F_y0 (alpha step 1e-4 rad around the peak, where F_y0 - S_Vy =
  D_y (1 - O(da^2))): 1e-6 relative.
"""

from __future__ import annotations

import dataclasses
import math
import sys
from pathlib import Path

import numpy as np
import pytest
from vehiclemodels.parameters_vehicle1 import parameters_vehicle1
from vehiclemodels.utils import tire_model as cr

from esp_cli.bundled import bundled_dir
from esp_cli.simulate import actuation_array, simulate
from esp_cli.vehicle import signals as s
from esp_cli.vehicle.model import initial_state, load_vehicle
from esp_cli.vehicle.tir import read_tir
from esp_cli.vehicle.tyre import cornering_stiffness, load_tyre, mf_forces, relaxation_lengths

VEHICLES = bundled_dir("vehicles")
TYRE_FILE = VEHICLES / "tyres" / "pac2002_commonroad.tir"
FULL_FILE = VEHICLES / "tyres" / "pac2002_chrono_sedan.tir"
STAND_IN = VEHICLES / "tyres" / "mf61_sample_205-60R15.tir"
CARS = ("ford_escort", "vw_vanagon")
LOADS = (2000.0, 3000.0, 4000.0, 5000.0, 6000.0)  # N
ALPHAS = (-0.3, -0.08, -0.02, -0.004, 0.0, 0.003, 0.015, 0.05, 0.12, 0.4)  # rad
KAPPAS = (-0.6, -0.15, -0.03, -0.004, 0.0, 0.002, 0.02, 0.08, 0.3)  # ours (ISO)
COMBINED = [(k, a) for k in (-0.2, -0.05, -0.01, 0.008, 0.04, 0.15) for a in (-0.1, -0.025, 0.006, 0.03, 0.09)]
EXACT = 1e-6  # relative, where the formulas agree exactly
KY_RESIDUAL_BOUND = 1e-5  # relative: x^2 / (1 + x^2) <= 6.3e-6 over 2-6 kN on both cars
CR_TYRE = parameters_vehicle1().tire  # the same tyre in every CommonRoad set


def import_bench():
    """bench/commonroad_crosscheck.py: our plant variants and both models' runs."""
    bench = str(Path(__file__).resolve().parents[1] / "bench")
    sys.path.insert(0, bench)
    try:
        import commonroad_crosscheck
    finally:
        sys.path.remove(bench)
    return commonroad_crosscheck


@pytest.fixture(scope="module")
def crosscheck():
    return import_bench()


@pytest.fixture(scope="module", params=CARS)
def car(request, crosscheck):
    """(name, plant) of a car like for like: the vehicle file on the load-linear CommonRoad tyre."""
    return request.param, crosscheck.our_plant(request.param, "like for like")


def close(ours: float, ref: float, rel: float = EXACT, floor: float = 1e-6) -> bool:
    return abs(ours - ref) <= rel * abs(ref) + floor


def ky_residual_factor(tyre, fz: float) -> float:
    """1 / (1 + x^2): the file's MF 5.2 K_y over CommonRoad's p_ky1 F_z (closed form of sin(2 atan x))."""
    tir = read_tir(TYRE_FILE)
    x = fz / (float(tir["PKY2"]) * tyre.FZ0)
    return 1.0 / (1.0 + x * x)


def cr_without_svx():
    """CommonRoad's tyre with S_vx = 0: its formula minus the shift it adds inside the sine."""
    return dataclasses.replace(CR_TYRE, p_vx1=0.0)


def cr_fx_mf_placement(kappa: float, fz: float) -> float:
    """CommonRoad's pure F_x with S_vx = p_vx1 F_z added outside the sine, as MF adds it."""
    return cr.formula_longitudinal(-kappa, 0.0, fz, cr_without_svx()) + CR_TYRE.p_vx1 * fz


def cr_tyre_with_our_ky(tyre, fz: float):
    return dataclasses.replace(CR_TYRE, p_ky1=CR_TYRE.p_ky1 * ky_residual_factor(tyre, fz))


# --------------------------------------------------------------------------- pure slip


@pytest.mark.parametrize("fz", LOADS)
def test_pure_lateral_force_is_commonroads(car, fz):
    _, plant = car
    t = plant.tyre_f
    exact_ref = cr_tyre_with_our_ky(t, fz)
    for alpha in ALPHAS:
        ours = mf_forces(t, fz, 0.0, alpha, 1.0, 1.0, False).fy
        assert close(ours, cr.formula_lateral(alpha, 0.0, fz, exact_ref)[0]), (fz, alpha)
        assert close(ours, cr.formula_lateral(alpha, 0.0, fz, CR_TYRE)[0], KY_RESIDUAL_BOUND), (fz, alpha)
        # the mirrored right-hand tyre: CommonRoad's formula is odd in alpha at zero camber
        right = mf_forces(t, fz, 0.0, alpha, 1.0, -1.0, False).fy
        assert close(right, cr.formula_lateral(alpha, 0.0, fz, exact_ref)[0]), (fz, alpha)


@pytest.mark.parametrize("fz", LOADS)
def test_pure_longitudinal_force_is_commonroads_with_svx_outside_the_sine(car, fz):
    _, plant = car
    for kappa in KAPPAS:
        ours = mf_forces(plant.tyre_f, fz, kappa, 0.0, 1.0, 1.0, False).fx
        assert close(ours, cr_fx_mf_placement(kappa, fz)), (fz, kappa)


@pytest.mark.parametrize("fz", LOADS)
def test_commonroads_svx_inside_the_sine_is_the_only_longitudinal_difference(car, fz):
    """CommonRoad's own F_x minus ours = D_x (sin(theta + S_vx) - sin(theta)) - S_vx (closed form)."""
    _, plant = car
    p = CR_TYRE
    d_x, s_vx = p.p_dx1 * fz, p.p_vx1 * fz
    b_x = p.p_kx1 * fz / (p.p_cx1 * d_x)
    for kappa in (*KAPPAS, -p.p_hx1):
        k = kappa + p.p_hx1
        theta = p.p_cx1 * math.atan(b_x * k - p.p_ex1 * (b_x * k - math.atan(b_x * k)))
        offset = d_x * (math.sin(theta + s_vx) - math.sin(theta)) - s_vx
        ours = mf_forces(plant.tyre_f, fz, kappa, 0.0, 1.0, 1.0, False).fx
        theirs = cr.formula_longitudinal(-kappa, 0.0, fz, p)
        assert abs(theirs - ours - offset) <= EXACT * d_x, (fz, kappa)
    if fz == 4000.0:  # the size stated in the file: -165 N at theta = 0
        at_zero = cr.formula_longitudinal(p.p_hx1, 0.0, fz, p) - mf_forces(plant.tyre_f, fz, -p.p_hx1, 0.0, 1.0, 1.0).fx
        assert -166.0 < at_zero < -165.0


# --------------------------------------------------------------------------- combined slip


@pytest.mark.parametrize("fz", (2000.0, 4000.0, 6000.0))
def test_combined_forces_are_commonroads(car, fz):
    _, plant = car
    t = plant.tyre_f
    exact_ref = cr_tyre_with_our_ky(t, fz)
    for kappa, alpha in COMBINED:
        f = mf_forces(t, fz, kappa, alpha, 1.0, 1.0, False)
        fx = cr.formula_longitudinal_comb(-kappa, alpha, cr_fx_mf_placement(kappa, fz), CR_TYRE)
        fy0, mu_y = cr.formula_lateral(alpha, 0.0, fz, exact_ref)
        fy = cr.formula_lateral_comb(-kappa, alpha, 0.0, mu_y, fz, fy0, exact_ref)
        assert close(f.fx, fx), (fz, kappa, alpha)
        assert close(f.fy, fy), (fz, kappa, alpha)
        # right-hand wheel: ours is the mirror image of CommonRoad's (left-hand) formula
        right = mf_forces(t, fz, kappa, alpha, 1.0, -1.0, False)
        fy0_m, mu_m = cr.formula_lateral(-alpha, 0.0, fz, exact_ref)
        fx_m = cr.formula_longitudinal_comb(-kappa, -alpha, cr_fx_mf_placement(kappa, fz), CR_TYRE)
        assert close(right.fx, fx_m), (fz, kappa, alpha)
        assert close(right.fy, -cr.formula_lateral_comb(-kappa, -alpha, 0.0, mu_m, fz, fy0_m, exact_ref))


def test_braking_straight_commonroads_side_force_pushes_ours_cancels(car):
    """At alpha = 0 CommonRoad gives both wheels of an axle the same kappa-induced side force
    S_vyk (one formula on every wheel); ours mirrors the right-hand tyre, so it cancels."""
    _, plant = car
    fz, kappa = 4000.0, -0.1
    fy0, mu_y = cr.formula_lateral(0.0, 0.0, fz, CR_TYRE)
    s_vyk = cr.formula_lateral_comb(-kappa, 0.0, 0.0, mu_y, fz, fy0, CR_TYRE)
    assert fy0 == 0.0 and abs(s_vyk) > 50.0  # N: about 0.03 mu_y F_z
    left = mf_forces(plant.tyre_f, fz, kappa, 0.0, 1.0, 1.0, False).fy
    right = mf_forces(plant.tyre_f, fz, kappa, 0.0, 1.0, -1.0, False).fy
    assert close(left, s_vyk) and left + right == pytest.approx(0.0, abs=1e-9)


# --------------------------------------------------------------------------- stiffness, relaxation


def test_cornering_stiffness_is_load_linear(car):
    """K_y = |p_ky1| F_z (CommonRoad's closed form) within the stated residual, so K_y(6 kN) /
    K_y(2 kN) = 3; the stand-in MF 6.1 tyre at the car's former LFZO gives 1.46 / 1.72 (load sensitive)."""
    name, plant = car
    for fz in LOADS:
        k = cornering_stiffness(plant.tyre_f, fz)
        assert k == pytest.approx(abs(CR_TYRE.p_ky1) * fz, rel=KY_RESIDUAL_BOUND)
        h = 1e-6  # central difference of the force at zero slip (S_Hy = S_Vy = 0)
        slope = mf_forces(plant.tyre_f, fz, 0.0, -h, 1.0, 1.0).fy - mf_forces(plant.tyre_f, fz, 0.0, h, 1.0, 1.0).fy
        assert slope / (2 * h) == pytest.approx(abs(CR_TYRE.p_ky1) * fz, rel=KY_RESIDUAL_BOUND)
    ratio = cornering_stiffness(plant.tyre_f, 6000.0) / cornering_stiffness(plant.tyre_f, 2000.0)
    assert ratio == pytest.approx(3.0, rel=2 * KY_RESIDUAL_BOUND)
    lfzo = {"ford_escort": 0.75, "vw_vanagon": 0.91}[name]
    old = load_tyre(STAND_IN, 2.0, {"LFZO": lfzo})
    assert cornering_stiffness(old, 6000.0) / cornering_stiffness(old, 2000.0) < 2.0


def test_relaxation_lengths_are_the_stand_ins_at_the_cars_loads(car):
    """The transient is kept as before the CommonRoad tyre (its model has no tyre lag): the
    stand-in's relaxation lengths (MF 6.1 sample file at the car's former LFZO) at each axle's
    static wheel load, to the rounding of the file's PTX1/PTY1 and the vehicle files' 1 / LFZO."""
    name, plant = car
    p = plant.p
    old = load_tyre(STAND_IN, 2.0, {"LFZO": {"ford_escort": 0.75, "vw_vanagon": 0.91}[name]})
    for got, fz in (((p.sigma_k_f, p.sigma_a_f), p.fz_static_f), ((p.sigma_k_r, p.sigma_a_r), p.fz_static_r)):
        assert got == pytest.approx(relaxation_lengths(old, fz), rel=1e-6)


# --------------------------------------------------------------------------- the full set (load terms)

FULL = read_tir(FULL_FILE)  # the file's coefficients as written: the closed forms' inputs
FZ0_FULL = FULL["FNOMIN"] * FULL["LFZO"]  # F_z0' = 4850 N x 0.81 = 3928.5 N
FULL_LOADS = (0.6 * FZ0_FULL, FZ0_FULL, 1.5 * FZ0_FULL)  # 2357, 3928.5, 5893 N
H = 1e-6  # rad (or slip): central-difference step


def mf52_pure(fz: float) -> dict[str, float]:
    """Closed forms of MF 5.2 pure slip at zero camber, all lambda = 1 (F_z0' = FNOMIN LFZO):
    D_x = (PDX1 + PDX2 dfz) F_z, K_x = F_z (PKX1 + PKX2 dfz) exp(PKX3 dfz), S_Hx = PHX1 + PHX2 dfz,
    D_y = (PDY1 + PDY2 dfz) F_z, K_y = PKY1 F_z0' sin(2 atan(F_z / (PKY2 F_z0'))),
    S_Hy = PHY1 + PHY2 dfz, S_Vy = F_z (PVY1 + PVY2 dfz)."""
    f = FULL
    dfz = (fz - FZ0_FULL) / FZ0_FULL
    return {
        "dx": (f["PDX1"] + f["PDX2"] * dfz) * fz,
        "kx": fz * (f["PKX1"] + f["PKX2"] * dfz) * math.exp(f["PKX3"] * dfz),
        "shx": f["PHX1"] + f["PHX2"] * dfz,
        "dy": (f["PDY1"] + f["PDY2"] * dfz) * fz,
        "ky": f["PKY1"] * FZ0_FULL * math.sin(2.0 * math.atan(fz / (f["PKY2"] * FZ0_FULL))),
        "shy": f["PHY1"] + f["PHY2"] * dfz,
        "svy": fz * (f["PVY1"] + f["PVY2"] * dfz),
        "dfz": dfz,
    }


def mf52_fy0(alpha: float, fz: float) -> float:
    """MF 5.2 pure F_y0 = D_y sin(C_y atan(B_y a - E_y (B_y a - atan(B_y a)))) + S_Vy, a = alpha +
    S_Hy, B_y = K_y / (C_y D_y), E_y = (PEY1 + PEY2 dfz) (1 - PEY3 sign(a))."""
    f, c = FULL, mf52_pure(fz)
    a = alpha + c["shy"]
    e = (f["PEY1"] + f["PEY2"] * c["dfz"]) * (1.0 - f["PEY3"] * math.copysign(1.0, a))
    b = c["ky"] / (f["PCY1"] * c["dy"])
    return c["dy"] * math.sin(f["PCY1"] * math.atan(b * a - e * (b * a - math.atan(b * a)))) + c["svy"]


@pytest.fixture(scope="module")
def full_tyre():
    """The full file as a vehicle loads it (no scaling override, as in the bundled cars)."""
    return load_tyre(FULL_FILE, 2.0, {})


def test_the_bundled_cars_run_the_full_set(full_tyre):
    for name in CARS:
        _, plant = load_vehicle(VEHICLES / f"{name}.yaml")
        assert plant.tyre_f == full_tyre and plant.tyre_r == full_tyre, name


@pytest.mark.parametrize("fz", FULL_LOADS)
def test_full_set_peak_factors_and_stiffnesses_are_the_mf52_closed_forms(full_tyre, fz):
    """D_x, D_y, K_x, K_y from the forces themselves: the peak of a dense F_y0 scan, and the slopes
    at the shifted origins (a = 0, kappa_x = 0, where B a = 0 and dF/da = B C D = K)."""
    c = mf52_pure(fz)
    f = mf_forces(full_tyre, fz, 0.0, 0.0, 1.0, 1.0, False)
    assert close(f.dx, c["dx"]) and close(f.dy, c["dy"])
    assert close(cornering_stiffness(full_tyre, fz), abs(c["ky"]))
    # K_y: slope of F_y at alpha = -S_Hy (our F_y is F_y0 at kappa = 0)
    a0 = -c["shy"]
    slope = (
        mf_forces(full_tyre, fz, 0.0, a0 + H, 1.0, 1.0).fy - mf_forces(full_tyre, fz, 0.0, a0 - H, 1.0, 1.0).fy
    ) / (2 * H)
    assert slope == pytest.approx(c["ky"], rel=1e-6)
    # K_x: slope of F_x at kappa = -S_Hx
    k0 = -c["shx"]
    slope = (
        mf_forces(full_tyre, fz, k0 + H, 0.0, 1.0, 1.0).fx - mf_forces(full_tyre, fz, k0 - H, 0.0, 1.0, 1.0).fx
    ) / (2 * H)
    assert slope == pytest.approx(c["kx"], rel=1e-6)
    # D_y: the peak of F_y0 - S_Vy on the positive-force side (alpha < 0 with PKY1 < 0)
    peak_at = -(math.tan(math.pi / (2 * FULL["PCY1"])) * FULL["PCY1"] * c["dy"] / abs(c["ky"])) - c["shy"]  # E ~ 0
    scan = np.linspace(1.5 * peak_at, 0.5 * peak_at, 20001)
    fy = np.array([mf_forces(full_tyre, fz, 0.0, a, 1.0, 1.0, False).fy for a in scan])
    assert fy.max() - c["svy"] == pytest.approx(c["dy"], rel=1e-6)
    # the whole pure-slip curve, both signs of alpha (PEY3 makes it asymmetric)
    for alpha in ALPHAS:
        assert close(mf_forces(full_tyre, fz, 0.0, alpha, 1.0, 1.0, False).fy, mf52_fy0(alpha, fz)), alpha


def test_full_set_at_its_nominal_load_and_its_load_sensitivity(full_tyre):
    """At F_z0' (dfz = 0): mu_y = PDY1, mu_x = PDX1, K_x / F_z = PKX1 and K_y / F_z0' = -PKY1
    sin(2 atan(1 / PKY2)) = 17.53 /rad (CommonRoad: 21.92 at every load). K_y(6 kN) / K_y(2 kN) =
    2.02 here; the load-linear file gives 3.00 and so fails the full set's closed form by 23 %."""
    f = mf_forces(full_tyre, FZ0_FULL, 0.0, 0.0, 1.0, 1.0, False)
    assert close(f.dy / FZ0_FULL, FULL["PDY1"]) and close(f.dx / FZ0_FULL, FULL["PDX1"])
    ky = cornering_stiffness(full_tyre, FZ0_FULL) / FZ0_FULL
    assert ky == pytest.approx(-FULL["PKY1"] * math.sin(2 * math.atan(1 / FULL["PKY2"])), rel=1e-12)
    assert ky == pytest.approx(17.53, abs=0.005)
    ratio = cornering_stiffness(full_tyre, 6000.0) / cornering_stiffness(full_tyre, 2000.0)
    assert ratio == pytest.approx(abs(mf52_pure(6000.0)["ky"] / mf52_pure(2000.0)["ky"]), rel=1e-12)
    assert ratio == pytest.approx(2.02, abs=0.005)
    linear = load_tyre(TYRE_FILE, 2.0, {})
    assert abs(cornering_stiffness(linear, 6000.0) / abs(mf52_pure(6000.0)["ky"]) - 1.0) > 0.2


@pytest.mark.parametrize("fz", FULL_LOADS)
def test_full_set_relaxation_lengths_are_the_mf52_closed_forms(full_tyre, fz):
    """MF 5.2: sigma_kappa = F_z (PTX1 + PTX2 dfz) exp(-PTX3 dfz) R0 / FNOMIN, sigma_alpha = PTY1
    sin(2 atan(F_z / (PTY2 F_z0'))) R0 LFZO (the LFZO factors MF 6.1 lacks; LSGKP = LSGAL = 1)."""
    f, dfz = FULL, mf52_pure(fz)["dfz"]
    r0 = f["UNLOADED_RADIUS"]
    sig_k = fz * (f["PTX1"] + f["PTX2"] * dfz) * math.exp(-f["PTX3"] * dfz) * r0 / f["FNOMIN"]
    sig_a = f["PTY1"] * math.sin(2 * math.atan(fz / (f["PTY2"] * FZ0_FULL))) * r0 * f["LFZO"]
    assert relaxation_lengths(full_tyre, fz) == pytest.approx((sig_k, sig_a), rel=1e-12)


# CommonRoad's coefficient -> the full file's key, for the ones CommonRoad gives (the P*1 and
# camber terms, and its combined slip); CommonRoad's p_dx3 has no key in Chrono's file (0)
SAME_KEYS = {
    **{f"p_{k}": "P" + k.upper() for k in ("cx1", "dx1", "dx3", "ex1", "kx1", "hx1", "vx1")},
    **{f"p_{k}": "P" + k.upper() for k in ("cy1", "dy1", "dy3", "ey1", "ky1", "hy1", "hy3", "vy1", "vy3")},
    **{f"r_{k}": "R" + k.upper() for k in ("bx1", "bx2", "cx1", "ex1", "hx1", "by1", "by2", "by3", "cy1", "ey1")},
    **{f"r_{k}": "R" + k.upper() for k in ("vy1", "vy3", "vy4", "vy5", "hy1", "vy6")},
}


def test_full_set_is_commonroads_tyre_coefficient_by_coefficient():
    """Every coefficient CommonRoad's parameter object gives (read through vehiclemodels) has the
    same value in the full file: the same tyre (R* too: read with the MF kappa, as the ADAMS data
    they come from; only the like-for-like file flips RHY1 and RVY6 to CommonRoad's s = -kappa)."""
    theirs = dataclasses.asdict(CR_TYRE)
    assert set(theirs) == set(SAME_KEYS)  # nothing of CommonRoad's left out
    for name, key in SAME_KEYS.items():
        assert FULL.get(key, 0.0) == theirs[name], name
    # ... and the load terms CommonRoad drops are there
    assert all(FULL[key] != 0.0 for key in ("PDX2", "PKX2", "PKX3", "PDY2", "PEY2", "PHY2", "PVY2"))


@pytest.mark.parametrize("fz", (0.6 * FZ0_FULL, FZ0_FULL, 5000.0))
def test_full_set_combined_slip_is_commonroads_on_its_own_pure_slip(full_tyre, fz):
    """CommonRoad's combined-slip functions take the pure-slip force (and mu_y) as inputs, and its
    R* have no load terms: fed with the full set's pure forces they give the full set's combined
    forces (left-hand wheel). The lateral one is fed the MF kappa itself: its formula is MF 5.2's
    term by term in the slip it is given, and this file's R* are meant for the MF kappa."""
    mu_y = mf52_pure(fz)["dy"] / fz
    for kappa, alpha in COMBINED:
        f = mf_forces(full_tyre, fz, kappa, alpha, 1.0, 1.0, False)
        fx0 = mf_forces(full_tyre, fz, kappa, 0.0, 1.0, 1.0, False).fx  # G_xa(alpha = 0) = 1
        fy0 = mf52_fy0(alpha, fz)
        assert close(f.fx, cr.formula_longitudinal_comb(-kappa, alpha, fx0, CR_TYRE)), (kappa, alpha)
        assert close(f.fy, cr.formula_lateral_comb(kappa, alpha, 0.0, mu_y, fz, fy0, CR_TYRE)), (kappa, alpha)


# --------------------------------------------------------------------------- the cars, like for like


@pytest.mark.parametrize("name", CARS)
def test_step_and_sine_within_the_issues_targets_of_commonroads_multibody_model(crosscheck, name):
    """Like for like (the car on CommonRoad's load-linear tyre): 1 deg road-wheel step at 80 km/h,
    steady yaw rate and a_y within 10 % of CommonRoad's MB model (measured +8.4 % Escort, -0.4 %
    Vanagon); 0.5 Hz sine of 2 deg at 20 m/s, peak yaw rate within 15 % (+5.5 %, +0.2 %). The
    car's former tyre data (stand-in MF 6.1 tyre + 0.25/0.3 deg/kN compliance steer) miss the step
    target (35-37 % low)."""
    res = crosscheck.run_set(name, diagnostics=False)
    ours, theirs, old = res[crosscheck.OURS], res[crosscheck.REFERENCE], res[crosscheck.STAND_IN_ROW]
    for key in ("r", "ay"):
        assert abs(ours["step"][key] / theirs["step"][key] - 1.0) <= crosscheck.STEP_TARGET, key
        assert abs(old["step"][key] / theirs["step"][key] - 1.0) > crosscheck.STEP_TARGET, key
        assert abs(ours["step"]["drift"]) < 0.005 and abs(theirs["step"]["drift"]) < 0.005  # settled
    assert abs(ours["sine"] / theirs["sine"] - 1.0) <= crosscheck.SINE_TARGET
    # axle cornering stiffnesses: CommonRoad's |p_ky1| x axle load; 1e-3 is the rounding of our
    # vehicle files' total-mass CoG (0.9174 m, ...) derived from CommonRoad's sprung-mass a, b
    assert ours["C"] == pytest.approx(theirs["C"], rel=1e-3)


@pytest.mark.parametrize("name", CARS)
def test_the_bundled_cars_difference_is_the_tyres_load_dependence(crosscheck, name):
    """The bundled car (full set) against itself like for like: its static axle stiffnesses are
    the MF 5.2 closed form 2 |K_y(F_z)| at CommonRoad's static wheel loads; the linear single-track
    model with them predicts most of the lower step yaw rate (-11.4 % Escort, -4.6 % Vanagon), and
    the lateral load transfer, which lowers a degressive axle stiffness, takes it a little further
    (measured -13.5 %, -7.2 %), by less than 4 points."""
    res = crosscheck.run_set(name, diagnostics=False)
    full, lin, theirs = res[crosscheck.BUNDLED], res[crosscheck.OURS], res[crosscheck.REFERENCE]
    wheel_loads = [c / (2.0 * abs(CR_TYRE.p_ky1)) for c in theirs["C"]]  # CommonRoad's, from init_mb's
    expected = [2.0 * abs(mf52_pure(fz)["ky"]) for fz in wheel_loads]
    assert full["C"] == pytest.approx(expected, rel=1e-3)  # the CoG rounding, as for the like-for-like car
    predicted = full["linear"].yaw_rate_gain(full["step"]["v"]) / lin["linear"].yaw_rate_gain(lin["step"]["v"]) - 1.0
    measured = full["step"]["r"] / lin["step"]["r"] - 1.0
    assert predicted < -0.03 and 0.0 < predicted - measured < 0.04
    assert full["step"]["r"] < theirs["step"]["r"] and full["sine"] < theirs["sine"]


def ramp_side_slip(plant, speed: float = 80 / 3.6, rate: float = math.radians(13.5)) -> float:
    """Max |beta| (deg) in a slow ramp steer: 80 km/h held, the steering-wheel angle ramped at
    13.5 deg/s (FMVSS 126's SIS rate) from 1 s to 270 deg and held 3 s, no ESP."""
    top, dt = math.radians(270.0), 1e-3
    n = int(round((1.0 + top / rate + 3.0) / dt))
    act = actuation_array(n)
    act[:, s.SWA] = np.clip(rate * (np.arange(n) * dt - 1.0), 0.0, top)
    rec, _, _ = simulate(plant, initial_state(plant, speed), act, dt, 1.0, target_speed=speed)
    return math.degrees(np.abs(rec[:, s.S_BETA]).max())


@pytest.mark.parametrize("name", CARS)
def test_on_the_full_set_a_slow_ramp_steer_at_80_kmh_does_not_spin_the_car(crosscheck, name):
    """The load terms make both cars understeer at the limit: |beta| stays below 4 deg (measured
    2.2 deg Escort, 3.8 deg Vanagon; the stand-in tyre 2.9 / 5.2 deg). On the load-linear tyre the
    Vanagon spins (|beta| 48 deg; past 15 deg at 96 deg of steering-wheel angle), the Escort does
    not (2.0 deg)."""
    assert ramp_side_slip(load_vehicle(VEHICLES / f"{name}.yaml")[1]) < 4.0
    if name == "vw_vanagon":
        assert ramp_side_slip(crosscheck.our_plant(name, "like for like")) > 15.0
