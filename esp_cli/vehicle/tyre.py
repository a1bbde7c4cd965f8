"""Magic Formula 6.1 tyre (and MF 5.2 / PAC2002 as its special case): pure and combined slip
forces, ISO sign convention.

Equations: Pacejka, *Tire and Vehicle Dynamics*, 3rd ed. (2012), §4.3.2 (MF 6.1 as
implemented by MF-Tyre), zero camber and no turn slip (all zeta factors = 1).
Coefficients come from a ``.tir`` property file; symbols match its keys.

Sign convention (ISO 8855 / TYDEX W-axes, as in the property file): longitudinal
slip kappa = -V_sx / |V_cx| (< 0 when braking), slip angle alpha with
tan(alpha) = V_sy / |V_cx|; with PKY1 < 0 a positive slip angle gives a negative
side force. A tyre mounted on the right-hand side is the mirror image of the
left-hand one (``side = -1``): F_y,right(alpha) = -F_y,left(-alpha), which makes a
symmetric vehicle respond exactly mirrored to mirrored inputs. The file states which
tyre it describes (TYRESIDE, 'LEFT' by default): a right-hand file is used unmirrored on
the right and mirrored on the left.

Inputs and outputs

=========  ===========================================  ======
signal     meaning                                      unit
=========  ===========================================  ======
fz         vertical load (clipped to >= 0)              N
kappa      longitudinal slip (relaxed)                  -
alpha      slip angle (relaxed, ~ tan alpha)            rad
lam_mu     road friction scaling mu_road / mu_nominal   -
side       +1 left-hand tyre, -1 right-hand tyre        -
fx, fy     forces in the wheel's ground plane           N
d_x, d_y   peak longitudinal / lateral force             N
=========  ===========================================  ======

Load dependency: dfz = (F_z - F_z0') / F_z0' with F_z0' = FNOMIN * LFZO; pressure
dependency: dpi = (p - NOMPRES) / NOMPRES (held constant per vehicle). Friction
scaling: lambda*_mu = LMUX/LMUY * lam_mu scales the peak factors; the shift terms
use lambda'_mu = A lambda* / (1 + (A - 1) lambda*) with A = 10 (Pacejka eq. 4.E8).
Combined slip uses the cosine weighting functions G_xa, G_yk normalised by their
values at zero slip, so they equal 1 exactly at zero combined slip and the pure-slip
stiffnesses are recovered. Finally the resultant is scaled back onto the friction
ellipse (F_x / D_x)^2 + (F_y / D_y)^2 <= 1 where it lies outside: MF 6.1's weighting
functions are fitted at the test surface's friction, and with lambda_mu scaling alone
(the slip stiffnesses do not scale) combined slip on mu = 0.3 would otherwise reach
1.3 times the friction limit. Pure slip is touched only at the peak, by at most the
vertical shift S_Vy (< 1 % of D_y for the MF 6.1 sample file; 3.6 % on mu = 1 and 9.6 % on
mu = 0.3 for the PAC2002 sedan file of the Escort and the Vanagon, whose PVY1 is 0.037: one
tyre of an axle is then cut at D_y while its mirror peaks at D_y - S_Vy, so the axle reaches
0.93-0.94 of its summed D_y, a known approximation of the ellipse centred at zero force).

MF 5.2 / PAC2002 files (FITTYP 6 or 21, or PROPERTY_FILE_FORMAT 'PAC2002') are loaded into the
same :class:`MFTyre` with the MF 6.1-only coefficients set so that MF 6.1 reduces to MF 5.2
(:data:`MF52_AS_MF61`: PKY4 = 2, no pressure terms); the compiled functions are the same.
Term by term at zero camber, no turn slip (MF-Tyre 5.2 equation manual as in MFeval; MSC Adams
PAC2002 documentation; Pacejka 2012 §4.3.2 for MF 6.1):

- pure F_x0, pure F_y0 and the combined-slip weights G_xa, G_yk, S_Vyk: identical with those
  values (MF 6.1's extra RBX3, RBY4, PKY5-7, PEY5, PPX*, PPY* multiply camber or dpi);
- camber terms (PDX3, PDY3, PEY4, PHY3 of MF 5.2, PKY3, PVY3-4, RVY3): all multiply the camber
  angle, which this plant holds at zero; they are not read;
- relaxation lengths: MF 5.2's carry a factor LFZO that :func:`relaxation_lengths` lacks; it is
  folded into LSGKP and LSGAL on loading (:func:`load_tyre`);
- the vertical shifts S_Vx, S_Vy: PAC2002 scales them by lambda_mu, this module (for both
  formats) by lambda'_mu = 10 lambda / (1 + 9 lambda) (eq. 4.E8); the two agree on the test
  surface (LMUX = LMUY = 1 and road scaling 1) and differ only by the small S_V elsewhere;
- the aligning moment M_z (MF 5.2: -t (F_y - S_Vyk) + M_zr + s F_x; MF 6.1 differs in camber and
  pressure terms) is not computed by this module;
- LMUV (friction decay with slip speed, both formats) is not modelled: a non-zero value is refused.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import NamedTuple

from ..config.vehicle import SCALING_NAMES, SIGNED_SCALING  # the .tir format's names: data, kept with the schema
from ..jit import hot
from .tir import mf_version, read_tir_lines
from .trig import atan, cos_c_atan, sin, sin_n_atan  # atan, sin: within 2 ulp of libm, 2-4x faster

_EPS = 1e-9  # avoids division by zero in B = K / (C D) at zero load
# SCALING_NAMES: the MF 6.1 scaling factors this implementation uses (all default to 1), with the schema.


class MFTyre(NamedTuple):
    """Read-only Magic Formula 6.1 coefficients (all floats, for compiled code)."""

    FZ0: float  # F_z0' = FNOMIN * LFZO, N
    R0: float  # unloaded radius, m
    DPI: float  # (p - NOMPRES) / NOMPRES
    SIDE: float  # +1: the file describes a left-hand tyre (TYRESIDE 'LEFT', the default), -1 a right-hand one
    LCX: float
    LMUX: float
    LEX: float
    LKX: float
    LHX: float
    LVX: float
    LCY: float
    LMUY: float
    LEY: float
    LKY: float
    LHY: float
    LVY: float
    LXAL: float
    LYKA: float
    LVYKA: float
    LSGKP: float
    LSGAL: float
    PCX1: float
    PDX1: float
    PDX2: float
    PEX1: float
    PEX2: float
    PEX3: float
    PEX4: float
    PKX1: float
    PKX2: float
    PKX3: float
    PHX1: float
    PHX2: float
    PVX1: float
    PVX2: float
    PPX1: float
    PPX2: float
    PPX3: float
    PPX4: float
    RBX1: float
    RBX2: float
    RCX1: float
    REX1: float
    REX2: float
    RHX1: float
    PTX1: float
    PTX2: float
    PTX3: float
    PCY1: float
    PDY1: float
    PDY2: float
    PEY1: float
    PEY2: float
    PEY3: float
    PKY1: float
    PKY2: float
    PKY4: float
    PHY1: float
    PHY2: float
    PVY1: float
    PVY2: float
    PPY1: float
    PPY2: float
    PPY3: float
    PPY4: float
    RBY1: float
    RBY2: float
    RBY3: float
    RCY1: float
    REY1: float
    REY2: float
    RHY1: float
    RHY2: float
    RVY1: float
    RVY2: float
    RVY4: float
    RVY5: float
    RVY6: float
    PTY1: float
    PTY2: float


# the file's own coefficients: every field but the derived ones and the scaling factors
_DERIVED_FIELDS = ("FZ0", "R0", "DPI", "SIDE")
_COEFF_NAMES = tuple(f for f in MFTyre._fields if f not in _DERIVED_FIELDS and f not in SCALING_NAMES)

# MF 5.2 (PAC2002) as a special case of the MF 6.1 formula this module evaluates. At zero camber
# and without turn slip the two differ in the pure- and combined-slip forces only by these MF 6.1
# coefficients, which MF 5.2 lacks; with the values below MF 6.1 is MF 5.2 term by term (checked
# against the MF 5.2 equations of the MF-Tyre equation manual as implemented in MFeval, M. Furlan,
# and MSC Adams' PAC2002 documentation; Pacejka, Tire and Vehicle Dynamics, 3rd ed. 2012, §4.3.2):
# - PKY4 = 2: MF 5.2 has K_ya = PKY1 F_z0' sin(2 atan(F_z / (PKY2 F_z0'))) LKY, the 2 fixed;
# - PPX1-4, PPY1-4 = 0 and dpi = 0: MF 5.2 has no inflation-pressure terms, its fit holds at the
#   pressure it was measured at (the vehicle's inflation pressure does not enter).
# An MF 5.2 file that carries one of these keys with another value is inconsistent and refused.
MF52_AS_MF61 = {"PKY4": 2.0, **{f"PP{axis}{i}": 0.0 for axis in "XY" for i in (1, 2, 3, 4)}}
# Terms in neither evaluation: LMUV (friction decay with slip speed, lambda*_mu = lambda_mu /
# (1 + LMUV V_s / V_0), Pacejka 2012 eq. 4.E7, in MF 5.2 and 6.1) is not modelled; a file
# that sets it non-zero would be silently evaluated without it, so it is refused.
UNMODELLED_ZERO = ("LMUV",)


def _as_mf61(path: Path, tir: dict[str, float | str], lines: dict[str, int]) -> dict[str, float | str]:
    """An MF 5.2 file's coefficients with the MF 6.1-only ones set so that MF 6.1 reduces to
    MF 5.2 (:data:`MF52_AS_MF61`), and NOMPRES dropped (dpi = 0)."""
    from ..errors import InputError

    out = dict(tir)
    for key, neutral in MF52_AS_MF61.items():
        got = tir.get(key, neutral)
        if got != neutral:
            shown = f"{got:g}" if isinstance(got, float) else repr(got[:40])
            raise InputError(
                path,
                key,
                f"line {lines[key]}: {shown}: an MF 6.1 coefficient in an MF 5.2 / PAC2002 file, whose formula "
                f"has {key} = {neutral:g} (no pressure terms, sin(2 atan(.)) in K_y); state FITTYP = 61 "
                f"if the file is MF 6.1, else remove the key",
            )
        out[key] = neutral
    out["NOMPRES"] = 0.0  # no pressure dependency: dpi = 0 whatever the vehicle's inflation pressure
    return out


class TyreForces(NamedTuple):
    """Result of :func:`mf_forces`."""

    fx: float  # longitudinal force, wheel frame, N
    fy: float  # lateral force, wheel frame, N
    dx: float  # peak longitudinal force D_x, N
    dy: float  # peak lateral force D_y, N
    kappa_lin: float  # D_x / K_xk: the slip at which the linear force would reach the peak
    alpha_lin: float  # D_y / K_ya, rad


def _file_side(path: Path, tir: dict[str, float | str], lines: dict[str, int]) -> float:
    """+1 for a file of a left-hand tyre, -1 for a right-hand one (key ``TYRESIDE`` of [MODEL],
    'LEFT' or 'RIGHT', any case; MF-Tyre takes a missing key as 'LEFT'). A file describes the
    tyre on the side it was measured on; on the other side of the car the tyre is its mirror
    image, F_y(alpha) -> -F_y(-alpha) (module doc)."""
    from ..errors import InputError

    side = tir.get("TYRESIDE", "LEFT")
    if isinstance(side, str) and side.strip().upper() in ("LEFT", "RIGHT"):
        return 1.0 if side.strip().upper() == "LEFT" else -1.0
    shown = f"{side:g}" if isinstance(side, float) else repr(side[:40])
    raise InputError(path, "TYRESIDE", f"line {lines['TYRESIDE']}: {shown}: must be 'LEFT' or 'RIGHT'")


def load_tyre(path: Path, inflation_pressure_bar: float, scaling: dict[str, float]) -> MFTyre:
    """Build :class:`MFTyre` from a property file, a pressure and scaling overrides.

    The file's coefficients are checked first (:func:`check_coefficients`): a tyre that
    ``esp check`` accepts gives finite forces of the right sign in ``esp run``."""
    from ..errors import InputError

    tir, lines = read_tir_lines(path)
    for key in UNMODELLED_ZERO:
        got = tir.get(key, 0.0)
        if got != 0.0:
            shown = f"{got:g}" if isinstance(got, float) else repr(got[:40])
            raise InputError(
                path, key, f"line {lines[key]}: {shown}: the friction decay with slip speed is not modelled; set 0"
            )
    mf52 = mf_version(tir) == "5.2"
    if mf52:
        tir = _as_mf61(path, tir, lines)
    for name, factor in scaling.items():
        if name not in SCALING_NAMES:
            raise InputError(path, f"scaling.{name}", f"unknown or unsupported scaling factor; use {SCALING_NAMES}")
        if not math.isfinite(factor) or (name not in SIGNED_SCALING and factor <= 0):
            raise InputError(path, f"scaling.{name}", f"{factor!r}: a scaling factor must be finite (and > 0 here)")

    def num(key: str, default: float | None = None) -> float:
        value = tir.get(key, default)
        if value is None or isinstance(value, str):
            where = f"line {lines[key]}: " if key in lines else ""
            raise InputError(path, key, f"{where}missing numeric coefficient")
        return float(value)

    for required in ("FNOMIN", "UNLOADED_RADIUS", "PCX1", "PDX1", "PKX1", "PCY1", "PDY1", "PKY1", "PKY2", "PKY4"):
        if required not in tir:
            raise InputError(path, required, "missing coefficient")
    lam = {name: float(scaling.get(name, num(name, 1.0))) for name in SCALING_NAMES}
    nompres = num("NOMPRES", 0.0)
    coeffs = {name: num(name, 0.0) for name in _COEFF_NAMES}
    check_coefficients(path, tir, lines, lam, scaling, inflation_pressure_bar)
    dpi = 0.0 if nompres <= 0 else (inflation_pressure_bar * 1e5 - nompres) / nompres
    lengths = {name: lam[name] for name in ("LSGKP", "LSGAL")}
    if mf52:
        # MF-Tyre 5.2 relaxation lengths (equation manual, as in MFeval's calculateRelax):
        # sigma_k = (PTX1 + PTX2 dfz) exp(-PTX3 dfz) R0 F_z / FNOMIN LSGKP,
        # sigma_a = PTY1 sin(2 atan(F_z / (PTY2 F_z0'))) R0 LFZO LSGAL: each LFZO times
        # :func:`relaxation_lengths` (which divides by F_z0' = FNOMIN LFZO, and has no LFZO factor).
        lengths = {name: value * lam["LFZO"] for name, value in lengths.items()}
    return MFTyre(
        FZ0=num("FNOMIN") * lam["LFZO"],
        R0=num("UNLOADED_RADIUS"),
        DPI=dpi,
        SIDE=_file_side(path, tir, lines),
        **({name: lam[name] for name in SCALING_NAMES if name != "LFZO"} | lengths),
        **coeffs,
    )


# Bounds of the coefficient check. Sanity bounds catch typos and overflow, far outside any fit:
COEFF_LIMIT = 1e4  # |P*, R*, L*|: fitted MF 6.1 coefficients stay below ~1e2 (RVY4 ~ 95 the largest
# in the bundled file); 1e4 keeps every product in the formula (a few coefficients x F_z <= 1e6 N) finite
FNOMIN_RANGE = (1.0, 1e6)  # N: dfz = F_z / F_z0 - 1 stays far from overflow for any wheel load
RADIUS_MAX = 2.0  # m, as the vehicle schema's rolling_radius: beyond any road tyre
NOMPRES_MIN = 1e4  # Pa (0.1 bar): MF property files give pressures in Pa; NOMPRES = 2 is a file in bar
PEAK_FRICTION_MAX = 10.0  # PDX1, PDY1: a road tyre's mu is below 2 (slicks ~1.8); 10 is a typo
EXPONENT_MAX = 10.0  # |PKX3|, |PTX3| in exp(p dfz): fitted values are O(1); bounded, exp stays finite
SHAPE_MAX = 2.0  # C of sin(C atan(.)): C > 2 makes the force change sign at large slip
DEFAULT_FZMAX_FACTOR = 3.0  # the load range checked when the file has no FZMAX: 3 F_z0


def check_coefficients(
    path: Path,
    tir: dict[str, float | str],
    lines: dict[str, int],
    lam: dict[str, float],
    scaling: dict[str, float],
    inflation_pressure_bar: float,
) -> None:
    """Refuse coefficients for which :func:`mf_forces`, :func:`peak_slip` or
    :func:`relaxation_lengths` would divide by zero, overflow, or return a force of the wrong
    sign; the error names the file, the key and its line.

    Each bound follows from the formula (Pacejka, *Tire and Vehicle Dynamics*, 3rd ed., 2012,
    §4.3.2, eq. 4.E1-4.E67; MF 6.1 in MF-Tyre/MF-Swift 6.1 documentation), over the load range
    F_z in [FZMIN, FZMAX] of the file's VERTICAL_FORCE_RANGE (0 and 3 F_z0 where it has none):

    - F_z0 = FNOMIN LFZO > 0: dfz = (F_z - F_z0) / F_z0 divides by it (eq. 4.E2a).
    - NOMPRES > 0 where given: dpi = (p - NOMPRES) / NOMPRES (eq. 4.E2b); |dpi| <= 1, the
      quadratic pressure terms are fitted near NOMPRES (PRESMIN-PRESMAX), not at 10 x it; the
      pressure factors (1 + PPX3 dpi + PPX4 dpi^2 ...) must stay > 0, else mu or K flips sign.
    - C_x = PCX1 LCX, C_y = PCY1 LCY in (0, 2]: B = K / (C D) divides by C (eq. 4.E16, 4.E26);
      peak_slip takes tan(pi / (2 C)); and sin(C atan(y)) keeps the force's sign only while
      C atan(y) < pi, i.e. C <= 2 (atan < pi / 2).
    - mu = PDX1 + PDX2 dfz, PDY1 + PDY2 dfz > 0 over the load range, PDX1, PDY1 < 10: the peak
      D = mu F_z divides the friction ellipse (F_x / D_x)^2 + (F_y / D_y)^2 and B.
    - K_x = F_z (PKX1 + PKX2 dfz) exp(PKX3 dfz) > 0 (eq. 4.E15): a negative slip stiffness
      pushes a braked wheel forward; |PKX3| bounded so exp stays finite.
    - K_y = PKY1 F_z0 sin(PKY4 atan(F_z / (PKY2 F_z0))) (eq. 4.E25) in this module's ISO
      convention needs PKY1 < 0 (a positive slip angle gives a negative side force), PKY2 > 0
      (a division, and the atan argument >= 0 for :func:`~.trig.sin_n_atan`) and
      0 < PKY4 atan(F_z,max / (PKY2 F_z0)) < pi, so K_y keeps its sign over the load range.
    - Relaxation lengths (MF 6.1 eq. 7.53-7.54): sigma_k = F_z (PTX1 + PTX2 dfz) exp(-PTX3 dfz)
      R0 / F_z0 > 0 and sigma_a = PTY1 sin(2 atan(F_z / (PTY2 F_z0))) R0 > 0: the plant's slip
      relaxation divides by them; so PTX1 + PTX2 dfz > 0, |PTX3| bounded, PTY1 > 0, PTY2 > 0.
    - Combined slip (eq. 4.E54, 4.E58): G is divided by its value at zero slip,
      cos(C atan(B S_H - E (B S_H - atan(B S_H)))); that normaliser must stay >= 0.5
      (|C| atan|y| <= pi / 3 at the largest B S_H), else the small shift S_H alone takes the
      weight half-way to zero and G is amplified without bound near a zero.
    - The scaling factors that scale a stiffness, friction, load or length (all but
      SIGNED_SCALING) > 0, as the vehicle schema requires of its overrides: LMUX = 0 gives
      D_x = 0 (a division above); lambda'_mu = 10 lambda / (1 + 9 lambda) needs lambda > -1/9.
    - Every MF coefficient |p| <= COEFF_LIMIT, FNOMIN in FNOMIN_RANGE, UNLOADED_RADIUS in
      (0, 2] m: sanity bounds against overflow, far outside any fitted file.
    """
    from ..errors import InputError

    def value(key: str, default: float = 0.0) -> float:
        got = tir.get(key, default)
        return default if isinstance(got, str) else float(got)

    def refuse(key: str, reason: str) -> InputError:
        shown = f"{value(key):g}" if key in tir else "absent (default)"
        where = f"line {lines[key]}: " if key in lines else ""
        field = f"scaling.{key}" if key in scaling else key
        if key in scaling:  # an override of the vehicle file, not the .tir's line
            shown, where = f"{scaling[key]:g}", ""
        return InputError(path, field, f"{where}{shown}: {reason}")

    for key in (*_COEFF_NAMES, *SCALING_NAMES):
        if key in tir and abs(value(key)) > COEFF_LIMIT:
            raise refuse(key, f"|value| above {COEFF_LIMIT:g}: no fitted Magic Formula coefficient is that large")
    for key in SCALING_NAMES:
        if key not in SIGNED_SCALING and not lam[key] > 0:
            raise refuse(key, "scales a stiffness, friction, load or length: it must be positive")
    fnomin = value("FNOMIN")
    if not FNOMIN_RANGE[0] <= fnomin <= FNOMIN_RANGE[1]:
        raise refuse("FNOMIN", f"the nominal load must lie in {FNOMIN_RANGE[0]:g}-{FNOMIN_RANGE[1]:g} N (> 0)")
    radius = value("UNLOADED_RADIUS")
    if not 0 < radius <= RADIUS_MAX:
        raise refuse("UNLOADED_RADIUS", f"the unloaded radius must lie in (0, {RADIUS_MAX:g}] m")
    dpi = 0.0
    if "NOMPRES" in tir and value("NOMPRES") != 0.0:  # 0: no pressure dependency (dpi = 0), as when absent
        nompres = value("NOMPRES")
        if not nompres >= NOMPRES_MIN:
            raise refuse("NOMPRES", f"dpi = (p - NOMPRES) / NOMPRES needs a pressure in Pa of at least {NOMPRES_MIN:g}")
        dpi = (inflation_pressure_bar * 1e5 - nompres) / nompres
        if not abs(dpi) <= 1.0:
            raise refuse(
                "NOMPRES",
                f"the inflation pressure {inflation_pressure_bar:g} bar is not within 0-2 x NOMPRES "
                f"({2 * nompres / 1e5:g} bar): the pressure terms (PPX*, PPY*) are fitted near NOMPRES",
            )
    for key, factor in (
        ("PPX1", 1 + value("PPX1") * dpi + value("PPX2") * dpi**2),
        ("PPX3", 1 + value("PPX3") * dpi + value("PPX4") * dpi**2),
        ("PPY1", 1 + value("PPY1") * dpi),
        ("PPY2", 1 + value("PPY2") * dpi),
        ("PPY3", 1 + value("PPY3") * dpi + value("PPY4") * dpi**2),
    ):
        if not factor > 0:
            raise refuse(key, f"its pressure factor is {factor:.3g} <= 0 at dpi = {dpi:.3g}: mu or K changes sign")

    fz0 = fnomin * lam["LFZO"]
    fz_lo = max(value("FZMIN", 0.0), 0.0)
    fz_hi = min(max(value("FZMAX", DEFAULT_FZMAX_FACTOR * fz0), fz0), FNOMIN_RANGE[1])
    fz_lo = min(fz_lo, fz0)
    ends = (fz_lo / fz0 - 1.0, fz_hi / fz0 - 1.0)  # dfz at the ends of the load range (all terms linear)
    span = f"over F_z {fz_lo:.0f}-{fz_hi:.0f} N"

    for key, scale, name in (("PCX1", "LCX", "C_x"), ("PCY1", "LCY", "C_y")):
        shape = value(key) * lam[scale]
        if not 0 < shape <= SHAPE_MAX:
            raise refuse(key, f"{name} = {key} * {scale} = {shape:g} must lie in (0, {SHAPE_MAX:g}]")
    for key, slope in (("PDX1", "PDX2"), ("PDY1", "PDY2")):
        mu = value(key)
        if not 0 < mu < PEAK_FRICTION_MAX:
            raise refuse(key, f"the peak friction coefficient must lie in (0, {PEAK_FRICTION_MAX:g})")
        if not all(mu + value(slope) * d > 0 for d in ends):
            raise refuse(slope, f"{key} + {slope} dfz (the peak friction) must stay > 0 {span}")
    for key in ("PKX3", "PTX3"):
        if abs(value(key)) > EXPONENT_MAX:
            raise refuse(key, f"the exponent exp({key} dfz) needs |{key}| <= {EXPONENT_MAX:g}")
    if not value("PKX1") > 0:
        raise refuse("PKX1", "the longitudinal slip stiffness K_x = F_z PKX1 ... must be positive")
    if not all(value("PKX1") + value("PKX2") * d > 0 for d in ends):
        raise refuse("PKX2", f"PKX1 + PKX2 dfz (the slip stiffness) must stay > 0 {span}")
    if not value("PKY1") < 0:
        raise refuse("PKY1", "K_y = PKY1 F_z0 ... must be negative (ISO: a positive slip angle, a negative F_y)")
    if not value("PKY2") > 0:
        raise refuse("PKY2", "the load of the cornering stiffness peak divides F_z: it must be positive")
    turn = value("PKY4") * math.atan(fz_hi / (value("PKY2") * (1 + value("PPY2") * dpi) * fz0))
    if not 0 < turn < math.pi:
        raise refuse("PKY4", f"sin(PKY4 atan(F_z / (PKY2 F_z0))) must stay > 0 {span} (0 < PKY4, argument < pi)")
    if not all(value("PTX1") + value("PTX2") * d > 0 for d in ends):
        raise refuse("PTX1", f"the relaxation length's PTX1 + PTX2 dfz must stay > 0 {span}")
    for key in ("PTY1", "PTY2"):
        if not value(key) > 0:
            raise refuse(key, "sigma_a = PTY1 sin(2 atan(F_z / (PTY2 F_z0))) R0 (the relaxation length) needs it > 0")

    for rc, rb, rb_scale, shifts, curv in (
        ("RCX1", "RBX1", "LXAL", ("RHX1", None), ("REX1", "REX2")),
        ("RCY1", "RBY1", "LYKA", ("RHY1", "RHY2"), ("REY1", "REY2")),
    ):
        b = abs(value(rb) * lam[rb_scale])  # the largest B of the weight: at zero slip of the other kind
        for d in ends:
            shift = value(shifts[0]) + (value(shifts[1]) * d if shifts[1] else 0.0)
            e = min(value(curv[0]) + value(curv[1]) * d, 1.0)
            u = b * abs(shift)
            y = u - e * (u - math.atan(u))  # increasing in u for E <= 1: the largest |y|
            if not abs(value(rc)) * math.atan(y) <= math.pi / 3:
                raise refuse(
                    shifts[0],
                    f"the combined-slip weight at zero slip, cos({rc} atan(B S_H ...)), is below 0.5 {span}: "
                    f"the shift S_H ({shifts[0]}) is no small shift",
                )


# inline: four calls per tyre sit in the force's dependency chain; LLVM does not inline it
@hot(inline=True)
def _weight(b: float, c: float, e: float, x: float) -> float:
    """cos(C atan(B x - E (B x - atan(B x)))), the MF combined-slip weighting shape.

    For |B x| < 2e-3 (the normaliser at a tiny horizontal shift) its Taylor series
    1 - C^2 u^2 / 2 + (C^2 (1 + E) / 3 + C^4 / 24) u^4 is used: the omitted O(u^6)
    term is below 1e-16, and three transcendental calls are saved on the hot path.
    """
    bx = b * x
    if abs(bx) < 2e-3:
        u2 = bx * bx
        c2 = c * c
        return 1.0 - 0.5 * c2 * u2 + (c2 * (1.0 + e) / 3.0 + c2 * c2 / 24.0) * u2 * u2
    return cos_c_atan(c, bx - e * (bx - atan(bx)))


@hot
def ellipse_clamp(fx: float, fy: float, dx: float, dy: float):
    """Scale (fx, fy) back onto the friction ellipse (fx/D_x)^2 + (fy/D_y)^2 = 1 if outside."""
    if abs(fx) + abs(fy) <= min(dx, dy):  # inside the inscribed diamond: no division needed
        return fx, fy
    ratio = (fx / dx) ** 2 + (fy / dy) ** 2
    if ratio > 1.0:
        scale = 1.0 / math.sqrt(ratio)
        return fx * scale, fy * scale
    return fx, fy


@hot(inline=True)
def mf_forces(
    t: MFTyre, fz: float, kappa: float, alpha: float, lam_mu: float, side: float, clamp: bool = True
) -> TyreForces:
    """Forces, peak factors and the slips at which the linear force would reach the peak
    (:class:`TyreForces`); see module doc. ``clamp=False`` leaves the friction-ellipse bound
    to a caller that applies it after adding forces of its own."""
    if fz <= 0.0:
        return TyreForces(0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    side = side * t.SIDE  # the wheel's side against the file's: a file used on its own side is not mirrored
    a = side * alpha  # mirror a tyre on the other side into the file's coefficients
    dfz = (fz - t.FZ0) / t.FZ0
    dpi = t.DPI
    lam_x = t.LMUX * lam_mu
    lam_y = t.LMUY * lam_mu
    lamp_x = 10.0 * lam_x / (1.0 + 9.0 * lam_x)
    lamp_y = 10.0 * lam_y / (1.0 + 9.0 * lam_y)

    # Pure longitudinal slip (eq. 4.E9-4.E18)
    kx = kappa + (t.PHX1 + t.PHX2 * dfz) * t.LHX
    cx = t.PCX1 * t.LCX
    mux = (t.PDX1 + t.PDX2 * dfz) * (1.0 + t.PPX3 * dpi + t.PPX4 * dpi * dpi) * lam_x
    dx = mux * fz
    ex = (t.PEX1 + t.PEX2 * dfz + t.PEX3 * dfz * dfz) * t.LEX
    ex *= 1.0 - t.PEX4 * (1.0 if kx > 0.0 else (-1.0 if kx < 0.0 else 0.0))
    ex = min(ex, 1.0)
    kxk = fz * (t.PKX1 + t.PKX2 * dfz) * math.exp(t.PKX3 * dfz) * (1.0 + t.PPX1 * dpi + t.PPX2 * dpi * dpi) * t.LKX
    bx = kxk / (cx * dx + _EPS)
    svx = fz * (t.PVX1 + t.PVX2 * dfz) * t.LVX * lamp_x
    bxk = bx * kx
    fx0 = dx * sin(cx * atan(bxk - ex * (bxk - atan(bxk)))) + svx

    # Pure lateral slip (eq. 4.E19-4.E30), zero camber
    kya = (
        t.PKY1 * t.FZ0 * (1.0 + t.PPY1 * dpi)
        * sin_n_atan(t.PKY4, fz / (t.PKY2 * (1.0 + t.PPY2 * dpi) * t.FZ0))
        * t.LKY
    )  # fmt: skip
    ay = a + (t.PHY1 + t.PHY2 * dfz) * t.LHY
    cy = t.PCY1 * t.LCY
    muy = (t.PDY1 + t.PDY2 * dfz) * (1.0 + t.PPY3 * dpi + t.PPY4 * dpi * dpi) * lam_y
    dy = muy * fz
    ey = (t.PEY1 + t.PEY2 * dfz) * (1.0 - t.PEY3 * (1.0 if ay > 0.0 else (-1.0 if ay < 0.0 else 0.0))) * t.LEY
    ey = min(ey, 1.0)
    by = kya / (cy * dy + _EPS)
    svy = fz * (t.PVY1 + t.PVY2 * dfz) * t.LVY * lamp_y
    bya = by * ay
    fy0 = dy * sin(cy * atan(bya - ey * (bya - atan(bya)))) + svy

    # Combined slip (eq. 4.E50-4.E67); cos(atan(x)) = 1 / sqrt(1 + x^2)
    bxa = t.RBX1 / math.sqrt(1.0 + (t.RBX2 * kappa) ** 2) * t.LXAL
    exa = min(t.REX1 + t.REX2 * dfz, 1.0)
    gxa = _weight(bxa, t.RCX1, exa, a + t.RHX1) / _weight(bxa, t.RCX1, exa, t.RHX1)
    fx = gxa * fx0

    byk = t.RBY1 / math.sqrt(1.0 + (t.RBY2 * (a - t.RBY3)) ** 2) * t.LYKA
    eyk = min(t.REY1 + t.REY2 * dfz, 1.0)
    shyk = t.RHY1 + t.RHY2 * dfz
    gyk = _weight(byk, t.RCY1, eyk, kappa + shyk) / _weight(byk, t.RCY1, eyk, shyk)
    dvyk = muy * fz * (t.RVY1 + t.RVY2 * dfz) / math.sqrt(1.0 + (t.RVY4 * a) ** 2)
    svyk = dvyk * sin(t.RVY5 * atan(t.RVY6 * kappa)) * t.LVYKA
    fy = gyk * fy0 + svyk
    if clamp:
        fx, fy = ellipse_clamp(fx, fy, dx, dy)
    return TyreForces(fx, side * fy, dx, dy, dx / (abs(kxk) + _EPS), dy / (abs(kya) + _EPS))


@hot
def cornering_stiffness(t: MFTyre, fz: float) -> float:
    """|dF_y/d alpha| at zero slip, N/rad: the magnitude of K_ya (eq. 4.E25)."""
    dpi = t.DPI
    return abs(
        t.PKY1 * t.FZ0 * (1.0 + t.PPY1 * dpi)
        * sin_n_atan(t.PKY4, fz / (t.PKY2 * (1.0 + t.PPY2 * dpi) * t.FZ0))
        * t.LKY
    )  # fmt: skip


@hot
def relaxation_lengths(t: MFTyre, fz: float):
    """(sigma_kappa, sigma_alpha) in m (MF 6.1 eq. 7.53, 7.54; zero camber)."""
    dfz = (fz - t.FZ0) / t.FZ0
    sig_k = fz * (t.PTX1 + t.PTX2 * dfz) * math.exp(-t.PTX3 * dfz) * (t.R0 / t.FZ0) * t.LSGKP
    sig_a = t.PTY1 * math.sin(2.0 * math.atan(fz / (t.PTY2 * t.FZ0))) * t.R0 * t.LSGAL
    return sig_k, sig_a


@hot(inline=True)
def peak_slip(t: MFTyre, fz: float, lam_mu: float) -> float:
    """|kappa| at the peak of the pure braking force F_x0 (zero slip angle).

    Solves C atan(B k - E (B k - atan(B k))) = pi / 2 for u = B k by fixed-point
    iteration u = (X - E atan u) / (1 - E), X = tan(pi / (2 C)); the braking peak then
    sits at |kappa| = u / B + S_Hx (vertical shift neglected). The ABS's target slip.
    """
    if fz <= 0.0:
        return 0.1
    dfz = (fz - t.FZ0) / t.FZ0
    dpi = t.DPI
    cx = t.PCX1 * t.LCX
    if cx <= 1.0:
        return 1.0  # no peak: the force rises monotonically
    dx = (t.PDX1 + t.PDX2 * dfz) * (1.0 + t.PPX3 * dpi + t.PPX4 * dpi * dpi) * t.LMUX * lam_mu * fz
    kxk = fz * (t.PKX1 + t.PKX2 * dfz) * math.exp(t.PKX3 * dfz) * (1.0 + t.PPX1 * dpi + t.PPX2 * dpi * dpi) * t.LKX
    bx = kxk / (cx * dx + _EPS)
    ex = min((t.PEX1 + t.PEX2 * dfz + t.PEX3 * dfz * dfz) * t.LEX * (1.0 + t.PEX4), 0.95)
    target = math.tan(0.5 * math.pi / cx)
    u = target
    for _ in range(6):
        u = (target - ex * atan(u)) / (1.0 - ex)
    shx = (t.PHX1 + t.PHX2 * dfz) * t.LHX  # the curve is shifted by S_Hx: kappa = kappa_x - S_Hx
    return min(max(u / bx + shx, 0.0), 1.0)
