"""Magic Formula 6.1 tyre against closed-form MF quantities and numeric references."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.optimize import minimize_scalar

from esp_cli.bundled import bundled_dir
from esp_cli.errors import InputError
from esp_cli.vehicle.tir import read_tir
from esp_cli.vehicle.tyre import cornering_stiffness, load_tyre, mf_forces, peak_slip

TIR = bundled_dir("vehicles") / "tyres" / "mf61_sample_205-60R15.tir"
LOADS = (2000.0, 4000.0, 6500.0)


@pytest.fixture(scope="module")
def tyre():
    return load_tyre(TIR, 2.0, {})  # at NOMPRES: all pressure terms vanish


@pytest.fixture(scope="module")
def tir():
    return read_tir(TIR)


def fy(t, fz, kappa, alpha, lam=1.0, side=1.0):
    return mf_forces(t, fz, kappa, alpha, lam, side).fy


def fx(t, fz, kappa, alpha, lam=1.0, side=1.0):
    return mf_forces(t, fz, kappa, alpha, lam, side).fx


def test_reads_property_file(tir):
    assert tir["FITTYP"] == 61
    assert tir["PKY1"] == -15.324 and tir["PDY1"] == 0.8785 and tir["FNOMIN"] == 4000
    assert tir["TYRESIDE"] == "Left"


def test_unreadable_file_names_file(tmp_path):
    bad = tmp_path / "bad.tir"
    bad.write_text("[MODEL]\nFITTYP = 52\n")
    with pytest.raises(InputError, match="FITTYP"):
        read_tir(bad)


@pytest.mark.parametrize("fz", LOADS)
def test_cornering_stiffness_closed_form(tyre, tir, fz):
    """K_ya = PKY1 F_z0 sin(PKY4 atan(F_z / (PKY2 F_z0))) from the file's own numbers."""
    fz0 = tir["FNOMIN"]
    expected = abs(tir["PKY1"] * fz0 * math.sin(tir["PKY4"] * math.atan(fz / (tir["PKY2"] * fz0))))
    assert cornering_stiffness(tyre, fz) == pytest.approx(expected, rel=1e-12)


@pytest.mark.parametrize("fz", LOADS)
def test_combined_slip_recovers_pure_cornering_stiffness(tyre, tir, fz):
    """At zero longitudinal slip the combined-slip weighting must leave dF_y/d alpha = K_ya.

    The slope is taken by central differences where the MF argument is zero
    (alpha = -S_Hy), where the pure curve's slope is exactly B C D = K_ya.
    """
    dfz = (fz - tir["FNOMIN"]) / tir["FNOMIN"]
    shy = tir["PHY1"] + tir["PHY2"] * dfz
    h = 1e-7
    slope = (fy(tyre, fz, 0.0, -shy + h) - fy(tyre, fz, 0.0, -shy - h)) / (2 * h)
    assert -slope == pytest.approx(cornering_stiffness(tyre, fz), rel=1e-6)


@pytest.mark.parametrize("fz", LOADS)
def test_combined_slip_recovers_pure_slip_stiffness(tyre, tir, fz):
    """At zero slip angle dF_x/d kappa = K_xk = F_z (PKX1 + PKX2 dfz) exp(PKX3 dfz)."""
    dfz = (fz - tir["FNOMIN"]) / tir["FNOMIN"]
    shx = tir["PHX1"] + tir["PHX2"] * dfz
    kxk = fz * (tir["PKX1"] + tir["PKX2"] * dfz) * math.exp(tir["PKX3"] * dfz)
    h = 1e-7
    slope = (fx(tyre, fz, -shx + h, 0.0) - fx(tyre, fz, -shx - h, 0.0)) / (2 * h)
    assert slope == pytest.approx(kxk, rel=1e-6)


def test_load_sensitivity_is_degressive(tyre):
    """Cornering stiffness and peak friction per unit load fall as the load rises."""
    k = [cornering_stiffness(tyre, fz) / fz for fz in LOADS]
    mu = [mf_forces(tyre, fz, 0.0, 0.1, 1.0, 1.0).dy / fz for fz in LOADS]
    assert k[0] > k[1] > k[2]
    assert mu[0] > mu[1] > mu[2]


@pytest.mark.parametrize("fz", LOADS)
def test_peak_lateral_force_is_dy(tyre, tir, fz):
    """max |F_y| over alpha equals D_y = (PDY1 + PDY2 dfz) F_z up to the vertical shift S_Vy."""
    dfz = (fz - tir["FNOMIN"]) / tir["FNOMIN"]
    dy = (tir["PDY1"] + tir["PDY2"] * dfz) * fz
    svy = abs(fz * (tir["PVY1"] + tir["PVY2"] * dfz))
    res = minimize_scalar(lambda a: fy(tyre, fz, 0.0, a), bounds=(0.0, 0.5), method="bounded")
    assert mf_forces(tyre, fz, 0.0, 0.1, 1.0, 1.0).dy == pytest.approx(dy, rel=1e-12)
    assert dy - svy - 1e-6 <= -res.fun <= dy + svy + 1e-6


@pytest.mark.parametrize("lam", [0.3, 0.7])
def test_road_friction_scales_peak_forces(tyre, lam):
    """The peak braking force scales with mu_road / mu_nominal (within the shift terms, 1 %)."""

    def peak(scale):
        res = minimize_scalar(lambda k: fx(tyre, 4000.0, k, 0.0, scale), bounds=(-0.5, 0.0), method="bounded")
        return -res.fun

    assert peak(lam) / peak(1.0) == pytest.approx(lam, rel=0.01)


@pytest.mark.parametrize("lam", [1.0, 0.3])
@pytest.mark.parametrize("fz", LOADS)
def test_peak_slip_finds_the_braking_force_peak(tyre, fz, lam):
    """The ABS target slip gives (within 0.5 %) the largest braking force, found numerically."""
    res = minimize_scalar(lambda k: fx(tyre, fz, k, 0.0, lam), bounds=(-1.0, 0.0), method="bounded")
    kappa = peak_slip(tyre, fz, lam)
    assert -fx(tyre, fz, -kappa, 0.0, lam) >= 0.995 * -res.fun


def test_right_tyre_is_mirror_of_left(tyre):
    for kappa in (-0.2, 0.0, 0.05):
        for alpha in (-0.2, -0.01, 0.0, 0.03, 0.3):
            left = mf_forces(tyre, 4200.0, kappa, -alpha, 1.0, 1.0)
            right = mf_forces(tyre, 4200.0, kappa, alpha, 1.0, -1.0)
            assert right.fx == left.fx
            assert right.fy == -left.fy


def test_combined_forces_inside_friction_ellipse(tyre):
    """Over kappa in [-1, 1], alpha in [-0.5, 0.5], three loads, mu 1 and 0.3: never outside."""
    worst = 0.0
    for fz in LOADS:
        for lam in (1.0, 0.3):
            for kappa in np.linspace(-1.0, 1.0, 81):
                for alpha in np.linspace(-0.5, 0.5, 81):
                    fxv, fyv, dx, dy, _, _ = mf_forces(tyre, fz, kappa, alpha, lam, 1.0)
                    worst = max(worst, (fxv / dx) ** 2 + (fyv / dy) ** 2)
    assert math.sqrt(worst) <= 1.0 + 1e-12


def test_combined_slip_reduces_side_force(tyre):
    """Braking at a fixed slip angle takes side force away (the ESP's secondary effect)."""
    free = abs(fy(tyre, 4000.0, 0.0, 0.05))
    braked = [abs(fy(tyre, 4000.0, k, 0.05)) for k in (-0.05, -0.1, -0.3)]
    assert free > braked[0] > braked[1] > braked[2]


def test_no_load_no_force(tyre):
    for fz in (0.0, -5.0):
        f = mf_forces(tyre, fz, -0.1, 0.1, 1.0, 1.0)
        assert (f.fx, f.fy, f.dx, f.dy) == (0.0, 0.0, 0.0, 0.0)


def test_unknown_scaling_factor_is_rejected():
    with pytest.raises(InputError, match="LMUZ"):
        load_tyre(TIR, 2.0, {"LMUZ": 1.0})


def _with_side(tmp_path, side_line: str | None):
    lines = [line for line in TIR.read_text().splitlines(True) if not line.startswith("TYRESIDE")]
    if side_line is not None:
        at = next(k for k, line in enumerate(lines) if line.startswith("FITTYP")) + 1
        lines.insert(at, side_line + "\n")
    path = tmp_path / "side.tir"
    path.write_text("".join(lines))
    return path


def test_a_right_hand_file_is_used_unmirrored_on_the_right(tyre, tmp_path):
    """TYRESIDE = 'RIGHT': the file describes the right-hand tyre, so on the right (side -1) it
    gives the file's own forces, which the LEFT file gives on the left, bit for bit; on the left
    its mirror. The sample's offsets (PHY1, PVY1 != 0) make the mirror differ from the file by
    more than 10 N near zero slip angle, so a reader that ignored TYRESIDE fails here. A missing
    key is 'LEFT' (MF-Tyre's default)."""
    right_file = load_tyre(_with_side(tmp_path, "TYRESIDE = 'right'  $ any case"), 2.0, {})
    differs = 0.0
    for kappa in (-0.1, 0.0, 0.05):
        for alpha in (-0.1, -0.005, 0.0, 0.01, 0.2):
            own = mf_forces(tyre, 4200.0, kappa, alpha, 1.0, 1.0)
            assert mf_forces(right_file, 4200.0, kappa, alpha, 1.0, -1.0) == own
            assert mf_forces(right_file, 4200.0, kappa, -alpha, 1.0, 1.0).fy == -own.fy
            differs = max(differs, abs(mf_forces(tyre, 4200.0, kappa, alpha, 1.0, -1.0).fy - own.fy))
    assert differs > 10.0
    assert load_tyre(_with_side(tmp_path, None), 2.0, {}) == tyre


def test_an_unknown_tyre_side_names_file_key_and_line(tmp_path):
    path = _with_side(tmp_path, "TYRESIDE = 'BOTH'")
    line = next(k for k, text in enumerate(path.read_text().splitlines(), start=1) if text.startswith("TYRESIDE"))
    with pytest.raises(InputError) as err:
        load_tyre(path, 2.0, {})
    assert str(path) in str(err.value) and "TYRESIDE" in str(err.value) and f"line {line}" in str(err.value)
