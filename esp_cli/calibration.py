"""``esp calibrate``: semi-steady-state cornering sweeps into a desired-value table.

Method (report §3.2, made explicit): for each speed of the grid the car runs at that
speed, held by the same PI speed controller ``esp run`` uses, on the same plant; the
steering-wheel angle then steps through the SWA grid from 0 upwards, each step a ramp at
``STEP_RATE`` (200 deg/s) to the next grid value, from the state the previous cell left.
A cell is read once the car is in a steady state there:

    steady  <=>  over the last ``WINDOW`` (0.25 s):  |Delta r| < 0.02 deg/s,
                 |Delta beta| < 0.005 deg, and |v - v_set| < 0.2 km/h,

checked at the end of every window after the ramp. The cell's values are the yaw rate,
side slip and lateral acceleration at that instant. No steady state within ``TIMEOUT``
(4 s) after the ramp -- beyond the limit, or a slow drift -- flags the cell 1 and holds
the last steady values; a spin -- |beta| beyond 20 deg, or beyond the kinematic side slip
atan(l_R tan(delta_SW / i_L) / l) plus 10 deg where that is larger (walking pace at full
lock) -- flags the cell and every larger angle at that speed 2 and holds them too (the
sweep of that speed stops). The positive half is then
mirrored exactly: table(v, -delta) = -table(v, delta).

The speeds run batched in compiled calls that release the GIL, one thread per core;
:func:`sweep` for one speed is the same kernel, and a test checks the two agree.
"""

from __future__ import annotations

import math
import os
import threading
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np

from . import __version__
from .bundled import is_installed_copy
from .constants import NO_TORQUE_LIMIT_NM, PLANT_STEP_S
from .desired_table import (
    FLAG_NOT_STEADY,
    FLAG_SPUN,
    FLAG_STEADY,
    Table,
    default_table_path,
    mirror,
    vehicle_hash,
    write_table,
)
from .driver.speed import speed_control
from .errors import InputError, require_text_path
from .jit import hot
from .vehicle import signals as s
from .vehicle.model import initial_state, load_vehicle
from .vehicle.plant import plant_step

DT = PLANT_STEP_S
STEP_RATE = math.radians(200.0)  # rad/s, ramp between grid angles
WINDOW = 0.25  # s
TIMEOUT = 4.0  # s after the ramp
TOL_R = math.radians(0.02)  # rad/s change over a window
TOL_BETA = math.radians(0.005)  # rad change over a window
TOL_V = 0.2 / 3.6  # m/s
SPIN_BETA = math.radians(20.0)
SETTLE_START = 1.0  # s of straight running at the held speed before the first cell, at least
SETTLE_MAX = 30.0  # s, at most

DEFAULT_SPEEDS_KMH = tuple(range(10, 181, 10))


def default_swa_grid_deg() -> np.ndarray:
    """0-60 deg every 2.5 deg (high speeds saturate early), 60-180 every 5, 180-720 every 20."""
    return np.unique(np.concatenate([np.arange(0, 60, 2.5), np.arange(60, 180, 5.0), np.arange(180, 720.1, 20.0)]))


@hot
def _sweep_one(plant, state, speed, swa_grid, mu, patches, out):
    """Sweep one speed from ``state``; out[k, :] = (r, beta, a_y, flag) for grid angle k."""
    sensor = np.zeros(s.N_SENSOR)
    act = np.zeros(s.N_ACT)
    act[s.TORQUE_LIMIT] = NO_TORQUE_LIMIT_NM
    act[s.CLUTCH] = 1.0
    integral = 0.0
    swa = 0.0
    window_steps = int(round(WINDOW / DT))
    # settle straight ahead at the held speed: at least SETTLE_START, then until the speed
    # has stayed within half the tolerance for a window (at most SETTLE_MAX)
    calm = 0
    for n in range(int(round(SETTLE_MAX / DT))):
        v = math.sqrt(state[s.VX] ** 2 + state[s.VY] ** 2)
        act[s.THROTTLE], act[s.P_DRIVER], integral = speed_control(speed, v, integral, DT)
        plant_step(state, act, plant, mu, patches, DT, sensor)
        calm = calm + 1 if abs(v - speed) < 0.5 * TOL_V else 0
        if n * DT >= SETTLE_START and calm >= window_steps:
            break
    last_r = 0.0
    last_beta = 0.0
    last_ay = 0.0
    spun = False
    for k in range(swa_grid.shape[0]):
        if spun:
            out[k, 0], out[k, 1], out[k, 2], out[k, 3] = last_r, last_beta, last_ay, FLAG_SPUN
            continue
        target = swa_grid[k]
        steps_after_ramp = 0
        steady = False
        r_ref = 1e9
        beta_ref = 1e9
        n_steps = 0
        while steps_after_ramp < TIMEOUT / DT:
            if swa < target:
                swa = min(swa + STEP_RATE * DT, target)
            else:
                steps_after_ramp += 1
            act[s.SWA] = swa
            v = math.sqrt(state[s.VX] ** 2 + state[s.VY] ** 2)
            act[s.THROTTLE], act[s.P_DRIVER], integral = speed_control(speed, v, integral, DT)
            plant_step(state, act, plant, mu, patches, DT, sensor)
            n_steps += 1
            # a spin: |beta| past 20 deg, or 10 deg past the kinematic side slip at full lock
            beta_kin = math.atan(plant.p.lr * math.tan(swa / plant.p.steer_ratio) / plant.p.wheelbase)
            limit = max(SPIN_BETA, abs(beta_kin) + 0.5 * SPIN_BETA)
            if abs(sensor[s.S_BETA]) > limit or not math.isfinite(sensor[s.S_R]):
                spun = True
                break
            if steps_after_ramp > 0 and steps_after_ramp % window_steps == 0:
                r, beta = sensor[s.S_R], sensor[s.S_BETA]
                if abs(r - r_ref) < TOL_R and abs(beta - beta_ref) < TOL_BETA and abs(sensor[s.S_V] - speed) < TOL_V:
                    steady = True
                    break
                r_ref, beta_ref = r, beta
        if steady:
            last_r, last_beta, last_ay = sensor[s.S_R], sensor[s.S_BETA], sensor[s.S_AY]
            out[k, 0], out[k, 1], out[k, 2], out[k, 3] = last_r, last_beta, last_ay, FLAG_STEADY
        else:
            out[k, 0], out[k, 1], out[k, 2] = last_r, last_beta, last_ay
            out[k, 3] = FLAG_SPUN if spun else FLAG_NOT_STEADY


@hot(nogil=True)
def _sweep_batch(plant, states, speeds, swa_grid, mu, patches, out):
    """Several speeds in one compiled call (the GIL released, so threads run in parallel)."""
    for i in range(speeds.shape[0]):
        _sweep_one(plant, states[i], speeds[i], swa_grid, mu, patches, out[i])


def sweep(plant, speed: float, swa_grid: np.ndarray, mu: float = 1.0) -> np.ndarray:
    """One speed (m/s) over SWA >= 0 (rad): (n_d, 4) of r, beta, a_y, flag."""
    out = np.zeros((1, swa_grid.size, 4))
    states = initial_state(plant, speed)[None, :]
    _sweep_batch(plant, states, np.array([float(speed)]), swa_grid, float(mu), np.zeros((0, 5)), out)
    return out[0]


def sweep_all(
    plant,
    speeds: np.ndarray,
    swa_grid: np.ndarray,
    mu: float = 1.0,
    workers: int | None = None,
    progress: Callable[[int, int], None] | None = None,
) -> np.ndarray:
    """All speeds on ``workers`` threads (default: every core): (n_v, n_d, 4). ``progress(done,
    total)`` is called (from the threads) as each speed's sweep ends."""
    speeds = np.asarray(speeds, float)
    workers = max(1, min(workers or os.cpu_count() or 1, speeds.size))
    out = np.zeros((speeds.size, swa_grid.size, 4))
    patches = np.zeros((0, 5))
    # interleave the speeds so each thread gets fast and slow ones alike
    chunks = [np.arange(k, speeds.size, workers) for k in range(workers)]

    done = [0]
    lock = threading.Lock()

    def work(index: np.ndarray) -> np.ndarray:
        part = np.zeros((index.size, swa_grid.size, 4))
        for j, i in enumerate(index):  # one speed a call: a progress tick each (a call takes seconds)
            state = initial_state(plant, speeds[i])[None, :]
            _sweep_batch(plant, state, speeds[i : i + 1], swa_grid, float(mu), patches, part[j : j + 1])
            if progress is not None:
                with lock:
                    done[0] += 1
                    progress(done[0], speeds.size)
        return part

    with ThreadPoolExecutor(max_workers=workers) as pool:
        for index, part in zip(chunks, pool.map(work, chunks), strict=True):
            out[index] = part
    return out


def check_grid(speeds_kmh, swa_deg, mu: float, where: str = "--grid") -> None:
    """Refuse a calibration grid the sweeps cannot run: every number finite (a NaN compares false
    with everything and would slip through the order checks below; mu = inf makes every cell spin
    and the table all zeros), at least two speeds, positive and strictly increasing, an SWA grid
    rising strictly from 0 to at most 720 deg, and 0 < mu < inf."""
    speeds_kmh = np.asarray(speeds_kmh, float)
    swa_deg = np.asarray(swa_deg, float)
    if not np.all(np.isfinite(speeds_kmh)):
        raise InputError(where, "speeds", "every speed must be a finite number (no nan, no inf)")
    if not np.all(np.isfinite(swa_deg)):
        raise InputError(where, "swa", "every steering-wheel angle must be a finite number (no nan, no inf)")
    if speeds_kmh.size < 2:
        raise InputError(where, "speeds", "give at least two speeds (the table interpolates between them)")
    if np.any(speeds_kmh <= 0):
        raise InputError(where, "speeds", "speeds must be positive")
    if np.any(np.diff(speeds_kmh) <= 0):
        raise InputError(where, "speeds", "speeds must increase")
    if swa_deg.size < 2 or swa_deg[0] != 0 or np.any(np.diff(swa_deg) <= 0) or swa_deg[-1] > 720:
        raise InputError(where, "swa", "the SWA grid must rise from 0 to at most 720 deg")
    if not (math.isfinite(mu) and mu > 0):
        raise InputError(where, "mu", f"mu must be a finite positive number, not {mu!r}")


def input_files(vehicle_file: Path, vehicle) -> list[Path]:
    """The files a calibration reads, resolved: the vehicle file and its tyre property files."""
    from .config.vehicle import tyre_path

    return [
        Path(vehicle_file).resolve(),
        *(tyre_path(vehicle_file, getattr(vehicle.tyres, a)) for a in ("front", "rear")),
    ]


def _is_input(path: Path, inputs: list[Path]) -> bool:
    """``path`` names one of ``inputs``: the same resolved path (a symlink to it too) or, for a file
    that exists, the same file (a hard link)."""
    if path.resolve() in inputs:
        return True
    try:
        return path.is_file() and any(os.path.samefile(path, other) for other in inputs if other.exists())
    except OSError:
        return False


def calibrate(
    vehicle_file: Path,
    out: Path | None = None,
    speeds_kmh=DEFAULT_SPEEDS_KMH,
    swa_deg: np.ndarray | None = None,
    mu: float = 1.0,
    progress: Callable[[int, int], None] | None = None,
) -> tuple[Path, Table, dict]:
    """Measure, mirror and store the table of a vehicle; returns (path, table, metadata).
    ``progress(speeds done, speeds)`` as each speed's sweep ends."""
    swa_deg = default_swa_grid_deg() if swa_deg is None else np.asarray(swa_deg, float)
    check_grid(speeds_kmh, swa_deg, mu)
    vehicle, plant = load_vehicle(vehicle_file)
    path = output_path(vehicle_file, vehicle, out)  # checked before the sweeps, not after
    require_text_path(os.path.realpath(path), "--out" if out is not None else None)  # pyarrow: UTF-8 paths only
    if path.is_dir():
        raise InputError(path, "--out", "is a folder; give the table's file name")
    if path.suffix.lower() != ".parquet" or _is_input(path, input_files(vehicle_file, vehicle)):
        raise InputError(path, "--out", "a table is written as a .parquet file, never over an input file")
    if out is not None and is_installed_copy(path):
        raise InputError(path, "--out", "is inside the installed package; write the table elsewhere")
    speeds = np.asarray(speeds_kmh, float) / 3.6
    swa_pos = np.radians(swa_deg)
    raw = sweep_all(plant, speeds, swa_pos, mu, progress=progress)
    swas, r = mirror(swa_pos, raw[:, :, 0])
    _, beta = mirror(swa_pos, raw[:, :, 1])
    _, ay = mirror(swa_pos, raw[:, :, 2])
    flags = np.concatenate([raw[:, :0:-1, 3], raw[:, :, 3]], axis=1).astype(np.int8)
    table = Table(speeds, swas, r, beta, ay, flags)
    metadata = {
        "vehicle": vehicle.name,
        "vehicle_file": str(vehicle_file),
        "vehicle_hash": vehicle_hash(vehicle_file, vehicle),
        "speeds_kmh": [float(v) for v in speeds_kmh],
        "swa_deg": [float(d) for d in swa_deg],
        "mu": mu,
        "method": (
            "semi-steady-state cornering at held speed (PI speed controller), SWA stepped through the grid at "
            f"{math.degrees(STEP_RATE):.0f} deg/s from the previous cell's state; steady when over {WINDOW} s "
            f"|dr| < {math.degrees(TOL_R)} deg/s, |dbeta| < {math.degrees(TOL_BETA)} deg, |v - v_set| < 0.2 km/h; "
            f"timeout {TIMEOUT} s -> flag 1, |beta| > 20 deg -> flag 2, both hold the last steady value; "
            "mirrored exactly to negative SWA"
        ),
        "flags": {"0": "steady", "1": "no steady state in time, last steady value held", "2": "spun, held"},
        "plant_step_s": DT,
        "tool_version": __version__,
    }
    write_table(path, table, metadata)
    return path, table, metadata


def unsteady_rows(table: Table) -> list[str]:
    """One line per speed whose cells did not all reach a steady state (flag 1: no steady state in
    time; 2: spun), both held at the last steady value: the speed, how many of its angles, from which
    angle on, and whether the whole row is held (the car cannot hold that speed, e.g. above its top
    speed). Read over the non-negative angles (the table is mirrored)."""
    half = table.swas >= 0.0
    out = []
    for k, v in enumerate(table.speeds):
        flags = table.flag[k, half]
        held = flags != FLAG_STEADY
        if not held.any():
            continue
        angles = np.degrees(table.swas[half])
        first = float(angles[np.argmax(held)])
        what = f"{int((flags == FLAG_NOT_STEADY).sum())} without a steady state, {int((flags == FLAG_SPUN).sum())} spun"
        if held[1:].all():
            out.append(f"{v * 3.6:.0f} km/h: the whole row is held ({what}); the car cannot hold this speed")
        else:
            share = f"{int(held.sum())} of {held.size} angles"
            out.append(f"{v * 3.6:.0f} km/h: {share} held from {first:g} deg on ({what})")
    return out


def plot_table(table: Table, metadata: dict, folder: Path) -> list[Path]:
    """Curves per speed and heat maps of the yaw rate and side slip (PNG)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    folder.mkdir(parents=True, exist_ok=True)
    name = metadata["vehicle"]
    paths = []
    swa_deg = np.degrees(table.swas)
    fig, axes = plt.subplots(1, 3, figsize=(15, 4.5))
    colours = plt.cm.viridis(np.linspace(0, 1, table.speeds.size))
    for i, v in enumerate(table.speeds):
        steady = table.flag[i] == 0
        for ax, values, scale in zip(
            axes,
            (table.yaw_rate, table.side_slip, table.lateral_acceleration),
            (180 / math.pi, 180 / math.pi, 1.0),
            strict=True,
        ):
            ax.plot(
                swa_deg, values[i] * scale, color=colours[i], lw=1, label=f"{v * 3.6:.0f} km/h" if i % 3 == 0 else None
            )
            ax.plot(swa_deg[~steady], values[i][~steady] * scale, "x", color=colours[i], ms=3)
    for ax, label in zip(axes, ("yaw rate (deg/s)", "side slip (deg)", "lateral acceleration (m/s²)"), strict=True):
        ax.set_xlabel("steering-wheel angle (deg)")
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=7, ncol=2)
    fig.suptitle(f"{name}: desired-value table, mu = {metadata['mu']} (x: held, not steady)")
    fig.tight_layout()
    paths.append(folder / "table_curves.png")
    fig.savefig(paths[-1], dpi=110)
    plt.close(fig)

    fig, axes = plt.subplots(1, 2, figsize=(13, 4.5))
    for ax, values, label in zip(
        axes, (table.yaw_rate, table.side_slip), ("yaw rate (deg/s)", "side slip (deg)"), strict=True
    ):
        mesh = ax.pcolormesh(swa_deg, table.speeds * 3.6, np.degrees(values), cmap="coolwarm", shading="nearest")
        fig.colorbar(mesh, ax=ax, label=label)
        ax.set_xlabel("steering-wheel angle (deg)")
        ax.set_ylabel("speed (km/h)")
    fig.suptitle(f"{name}: desired-value table (heat map)")
    fig.tight_layout()
    paths.append(folder / "table_heatmap.png")
    fig.savefig(paths[-1], dpi=110)
    plt.close(fig)
    return paths


__all__ = ["calibrate", "default_swa_grid_deg", "plot_table", "sweep", "sweep_all", "unsteady_rows"]


def cache_table_path(vehicle_file: Path, vehicle) -> Path:
    """A table in the user's cache folder (``platformdirs``: ~/.cache/esp/tables on Linux), named by
    the vehicle file and its content hash, so two versions of one file never share a table."""
    from platformdirs import user_cache_path

    stem = f"{Path(vehicle_file).stem}-{vehicle_hash(vehicle_file, vehicle)[:12]}"
    return user_cache_path("esp", appauthor=False) / "tables" / f"{stem}.table.parquet"


def output_path(vehicle_file: Path, vehicle, out: Path | None = None) -> Path:
    """Where ``esp calibrate`` writes: ``out`` if given; beside the vehicle file (a source checkout's
    ``vehicles/`` included: what runs read); for a vehicle of the installed package in the user's
    cache folder, never into the package (its shipped table is what runs read: the same file, the
    same table)."""
    if out is not None:
        return Path(out)
    if is_installed_copy(vehicle_file):
        return cache_table_path(vehicle_file, vehicle)
    return default_table_path(vehicle_file)


def table_file(vehicle_file: Path, vehicle, path: Path | None = None) -> Path:
    """Where the vehicle's table is (or will be): beside the vehicle file by default; where that
    folder is read-only and holds none, in the user's cache folder (:func:`cache_table_path`)."""
    path = Path(path) if path is not None else default_table_path(vehicle_file)
    if not os.access(path.parent, os.W_OK) and not path.exists():
        path = cache_table_path(vehicle_file, vehicle)
    return path


def ensure_table(vehicle_file: Path, vehicle, path: Path | None = None) -> Table:
    """The vehicle's table for a variant that needs one: read (hash checked, a mismatch is an
    InputError), or calibrated first when there is none (see :func:`table_file`)."""
    from .desired_table import load_for_vehicle

    path = table_file(vehicle_file, vehicle, path)
    if not path.exists():
        calibrate(vehicle_file, path)
    return load_for_vehicle(path, vehicle_file, vehicle)
