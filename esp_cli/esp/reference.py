"""Desired values of the ESP (DESIGN.md §4.1, report eq. 2.1-2.2 and §3.2).

Single-track reference, delta = delta_SW / i_L the road-wheel angle, l the wheelbase:

    r_des    = v delta / (l (1 + v^2 / v_ch^2)),     |r_des| <= r_max = k_r mu g / v
    beta_des = rho (l_R - m l_F v^2 / (C_2 l)),      rho = r_des / v (with the clamped r_des)
    |beta_des| <= beta_max = atan(0.02 mu g)          (0.02 in s^2/m)

Table reference (the redesigned ESP): r_des and beta_des read from the vehicle's
calibrated table over (v, delta_SW) by bilinear interpolation (:mod:`esp_cli.desired_table`).
mu is the ESP's friction estimate mu_hat = sum F_max,i / sum F_z,i (DESIGN §4.6).
"""

from __future__ import annotations

import math

import numpy as np

from ..constants import G
from ..desired_table import lookup
from ..jit import hot


@hot
def limits(v: float, mu: float, k_r: float, beta_factor: float):
    """(r_max rad/s, beta_max rad) at speed v (m/s) and friction mu."""
    return k_r * mu * G / max(v, 0.1), math.atan(beta_factor * mu * G)


@hot
def single_track_reference(v, swa, mu, steer_ratio, wheelbase, lf, lr, mass, c_rear, v_ch, k_r, beta_factor):
    """(r_des, beta_des) of the single-track model with its limits (SI units)."""
    delta = swa / steer_ratio
    r = v * delta / (wheelbase * (1.0 + v * v / (v_ch * v_ch)))
    r_max, beta_max = limits(v, mu, k_r, beta_factor)
    r = min(max(r, -r_max), r_max)
    rho = r / max(v, 0.1)
    beta = rho * (lr - mass * lf * v * v / (c_rear * wheelbase))
    return r, min(max(beta, -beta_max), beta_max)


@hot
def table_reference(v, swa, speeds, swas, r_table, beta_table):
    """(r_des, beta_des) from the calibrated table (bilinear; held at the grid's edges)."""
    return lookup(speeds, swas, r_table, v, swa), lookup(speeds, swas, beta_table, v, swa)


@hot
def single_track_reference_series(v, swa, mu, steer_ratio, wheelbase, lf, lr, mass, c_rear, v_ch, k_r, beta_factor):
    """:func:`single_track_reference` along a record (arrays v, swa): (r_des, beta_des) arrays;
    one compiled loop instead of a Python call per sample when a run is evaluated."""
    r = np.empty(v.shape[0])
    beta = np.empty(v.shape[0])
    for k in range(v.shape[0]):
        r[k], beta[k] = single_track_reference(
            v[k], swa[k], mu, steer_ratio, wheelbase, lf, lr, mass, c_rear, v_ch, k_r, beta_factor
        )
    return r, beta
