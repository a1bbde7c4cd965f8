"""The tyre's aligning moment M_z, Magic Formula 6.1 at zero camber, for compliance steer.

Equations: Pacejka, *Tire and Vehicle Dynamics*, 3rd ed. (2012), §4.3.2, pure slip eq.
4.E31-4.E49 and combined slip eq. 4.E71-4.E78 (MF-Tyre 6.1), with zero camber (gamma = 0)
and no turn slip (all zeta = 1); symbols match the ``.tir`` keys. With dfz = (F_z - F_z0') /
F_z0', dpi the pressure term and lambda*_mu = LMUY mu_road / mu_nominal:

    alpha_t = alpha + S_Ht,  S_Ht = QHZ1 + QHZ2 dfz                      trail's slip angle
    alpha_r = alpha + S_Hf,  S_Hf = S_Hy + S_Vy / K_ya                   residual's slip angle
    alpha_eq = sqrt(alpha^2 + (K_xk / K_ya)^2 kappa^2) sign(alpha)       (each of t, r; combined slip)
    B_t = (QBZ1 + QBZ2 dfz + QBZ3 dfz^2) LKY / lambda*_mu    C_t = QCZ1
    D_t = F_z (R0 / F_z0') (QDZ1 + QDZ2 dfz) (1 - PPZ1 dpi) LTR
    E_t = min((QEZ1 + QEZ2 dfz + QEZ3 dfz^2) (1 + QEZ4 (2/pi) atan(B_t C_t alpha_t)), 1)
    t   = D_t cos(C_t atan(B_t a - E_t (B_t a - atan(B_t a)))) cos(alpha),   a = alpha_t,eq
    B_r = QBZ9 LKY / lambda*_mu + QBZ10 B_y C_y
    D_r = F_z R0 (QDZ6 + QDZ7 dfz) LRES lambda*_mu cos(alpha)
    M_zr = D_r cos(atan(B_r alpha_r,eq))
    s   = R0 (SSZ1 + SSZ2 F_y / F_z0') LS
    M_z = -t F_y + M_zr + s F_x                                           (N m, ISO 8855: about z up)

K_ya, B_y, C_y, S_Hy, S_Vy and K_xk are the force model's (:mod:`.tyre`, eq. 4.E10-4.E30),
recomputed here from its coefficients; F_x, F_y are the forces the plant applies (wheel
frame, N), F'_y = F_y at zero camber. cos(alpha) = 1 / sqrt(1 + alpha^2) (the relaxed
slip angle stands for tan alpha). A right-hand tyre is the mirror of the left-hand one:
M_z,right(alpha, F_y) = -M_z,left(-alpha, -F_y), as the forces are (``side = -1``).
Forward rolling assumed (sign(V_cx) = +1: the compliance steer is a rolling effect; at
standstill the slips and so M_z vanish anyway).

Only the compliance steer reads M_z (:func:`esp_cli.vehicle.plant.contact`); its direct share
of the yaw moment (|M_z| ~ 0.03 m |F_y| against the axle's lever of 1.2-1.6 m, about 2 %) is
left out, as before this module: the bundled results stay as they were.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import NamedTuple

from ..jit import hot
from .trig import atan
from .tyre import MFTyre

_EPS = 1e-9  # keeps B = K / (C D) and K_xk / K_ya finite at zero load

#: The .tir keys of the aligning moment at zero camber; a missing one reads 0 (its term off),
#: except the scaling factors, which read 1 (MF-Tyre's defaults).
MZ_KEYS = (
    "QBZ1", "QBZ2", "QBZ3", "QBZ9", "QBZ10", "QCZ1", "QDZ1", "QDZ2", "QDZ6", "QDZ7",
    "QEZ1", "QEZ2", "QEZ3", "QEZ4", "QHZ1", "QHZ2", "SSZ1", "SSZ2", "PPZ1",
)  # fmt: skip
MZ_SCALING = ("LTR", "LRES", "LS")
#: What an aligning moment cannot do without: the trail's peak, shape and slope.
MZ_REQUIRED = ("QBZ1", "QCZ1", "QDZ1")


class MZTyre(NamedTuple):
    """Read-only aligning-moment coefficients of one axle's tyre (floats, for compiled code)."""

    LTR: float
    LRES: float
    LS: float
    QBZ1: float
    QBZ2: float
    QBZ3: float
    QBZ9: float
    QBZ10: float
    QCZ1: float
    QDZ1: float
    QDZ2: float
    QDZ6: float
    QDZ7: float
    QEZ1: float
    QEZ2: float
    QEZ3: float
    QEZ4: float
    QHZ1: float
    QHZ2: float
    SSZ1: float
    SSZ2: float
    PPZ1: float


def load_aligning(path: Path, required: bool) -> MZTyre:
    """The aligning-moment coefficients of the property file at ``path``.

    ``required``: the vehicle steers with M_z (an aligning compliance != 0), so a file without
    the trail's coefficients (:data:`MZ_REQUIRED`) is an InputError naming the file and the key;
    otherwise missing keys read 0 (the moment is never evaluated)."""
    from ..errors import InputError
    from .tir import read_tir_lines

    tir, lines = read_tir_lines(path)

    def num(key: str, default: float) -> float:
        value = tir.get(key, default)
        if isinstance(value, str):
            raise InputError(path, key, f"line {lines[key]}: not a number")
        return float(value)

    if required:
        for key in MZ_REQUIRED:
            if key not in tir:
                need = ", ".join(MZ_REQUIRED)
                raise InputError(path, key, f"missing coefficient: the aligning-moment compliance steer needs {need}")
    return MZTyre(**{k: num(k, 1.0) for k in MZ_SCALING}, **{k: num(k, 0.0) for k in MZ_KEYS})


@hot(inline=True)
def aligning_moment(
    t: MFTyre, a: MZTyre, fz: float, kappa: float, alpha: float, fx: float, fy: float, lam_mu: float, side: float
) -> float:
    """Aligning moment M_z (N m) of a tyre at load ``fz`` (N), slips ``kappa``, ``alpha`` (rad)
    carrying the forces ``fx``, ``fy`` (N, wheel frame), friction scaling ``lam_mu``, on the
    ``side`` +1 left / -1 right; see the module doc for the equations."""
    if fz <= 0.0:
        return 0.0
    side = side * t.SIDE  # against the file's side (TYRESIDE), as the forces
    al = side * alpha  # mirrored into the file's tyre
    fyl = side * fy
    dfz = (fz - t.FZ0) / t.FZ0
    dpi = t.DPI
    lam_y = t.LMUY * lam_mu
    lamp_y = 10.0 * lam_y / (1.0 + 9.0 * lam_y)
    # the lateral force model's stiffness, shape and shifts (eq. 4.E19-4.E29, gamma = 0)
    kya = (
        t.PKY1 * t.FZ0 * (1.0 + t.PPY1 * dpi)
        * math.sin(t.PKY4 * math.atan(fz / (t.PKY2 * (1.0 + t.PPY2 * dpi) * t.FZ0)))
        * t.LKY
    )  # fmt: skip
    cy = t.PCY1 * t.LCY
    dy = (t.PDY1 + t.PDY2 * dfz) * (1.0 + t.PPY3 * dpi + t.PPY4 * dpi * dpi) * lam_y * fz
    by = kya / (cy * dy + _EPS)
    shy = (t.PHY1 + t.PHY2 * dfz) * t.LHY
    svy = fz * (t.PVY1 + t.PVY2 * dfz) * t.LVY * lamp_y
    kxk = fz * (t.PKX1 + t.PKX2 * dfz) * math.exp(t.PKX3 * dfz) * (1.0 + t.PPX1 * dpi + t.PPX2 * dpi * dpi) * t.LKX
    ratio = kxk / (kya + math.copysign(_EPS, kya))
    kk = ratio * ratio * kappa * kappa
    # pneumatic trail
    alpha_t = al + a.QHZ1 + a.QHZ2 * dfz
    alpha_t_eq = math.copysign(math.sqrt(alpha_t * alpha_t + kk), alpha_t)
    bt = (a.QBZ1 + a.QBZ2 * dfz + a.QBZ3 * dfz * dfz) * t.LKY / (lam_y + _EPS)
    ct = a.QCZ1
    dt = fz * (t.R0 / t.FZ0) * (a.QDZ1 + a.QDZ2 * dfz) * (1.0 - a.PPZ1 * dpi) * a.LTR
    et = (a.QEZ1 + a.QEZ2 * dfz + a.QEZ3 * dfz * dfz) * (1.0 + a.QEZ4 * (2.0 / math.pi) * atan(bt * ct * alpha_t))
    et = min(et, 1.0)
    cos_a = 1.0 / math.sqrt(1.0 + al * al)
    u = bt * alpha_t_eq
    trail = dt * math.cos(ct * atan(u - et * (u - atan(u)))) * cos_a
    # residual moment
    alpha_r = al + shy + svy / (kya + math.copysign(_EPS, kya))
    alpha_r_eq = math.copysign(math.sqrt(alpha_r * alpha_r + kk), alpha_r)
    br = a.QBZ9 * t.LKY / (lam_y + _EPS) + a.QBZ10 * by * cy
    dr = fz * t.R0 * (a.QDZ6 + a.QDZ7 * dfz) * a.LRES * lam_y * cos_a
    mzr = dr / math.sqrt(1.0 + (br * alpha_r_eq) ** 2)  # cos(atan(x)) = 1 / sqrt(1 + x^2)
    arm = t.R0 * (a.SSZ1 + a.SSZ2 * fyl / t.FZ0) * a.LS
    return side * (-trail * fyl + mzr + arm * fx)
