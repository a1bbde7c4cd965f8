"""What a specification finds in the store before it runs: its plan keys on the stored rows, and
the store's index of specifications, which lets a re-run of stored runs skip them whole.

A specification's runs, their ids and their rows follow from what :func:`spec_key` hashes: every
field of the specification, the vehicle's fingerprint (its resolved data and tyre files), the
desired-value table's digest (``redesigned``), the tool's version and the plant step; how they
follow (a series' amplitudes from its SIS run) is the maneuver type's business and is the same
every time. So once a specification has run, the store's index (:func:`esp_cli.store.read_index`)
keeps its key with the ids of its runs, and a later run of the same key whose runs are all stored
whole and unchanged (their files' stamps, :func:`esp_cli.store.indexed_rows`), none ``failed``,
returns their rows without preparing the car, loading the step loop or reading a timeseries:
what :meth:`esp_cli.suites.execute.Context.single` would have returned, run by run (with the plan
keys of this suite, :func:`refresh_plan_keys`, as it does). Anything else, or ``--force``, goes
the usual way, and the index learns its runs afterwards.
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import fields
from functools import lru_cache
from pathlib import Path

from .. import __version__, store
from ..constants import PLANT_STEP_S
from . import vehicles
from .spec import RunSpec

KEY_FORMAT = 1  # bump when what a specification's runs depend on changes


def plan_keys(spec: RunSpec) -> dict:
    """What the report orders and groups by, from the plan rather than the run's content: the
    maneuver's position in its suite and its untagged name (not part of the run id)."""
    keys = {"maneuver_name": spec.base_name or spec.maneuver.name}
    if spec.position is not None:
        keys["suite_position"] = spec.position
    return keys


def _stored_plan_keys(config_json: str | None) -> dict | None:
    """The plan keys a row's ``config_json`` holds (None for a key it lacks); None when it is no JSON."""
    try:
        config = json.loads(config_json or "{}")
    except (json.JSONDecodeError, TypeError):
        return None
    return {k: config.get(k) for k in ("maneuver_name", "suite_position")} if isinstance(config, dict) else None


def refresh_plan_keys(store_dir: Path, stored: dict, spec: RunSpec, known: dict | None = None) -> bool:
    """A stored run met again in another (or a reordered) suite takes that suite's plan keys,
    so the report follows the suite the user ran last; only the runs row is rewritten. Returns
    whether it was. ``known``: the row's plan keys, read before (the index keeps them)."""
    keys = plan_keys(spec)
    if known is not None and all(known.get(k) == v for k, v in keys.items()):
        return False
    try:
        config = json.loads(stored.get("config_json") or "{}")
    except json.JSONDecodeError:
        return False
    if all(config.get(k) == v for k, v in keys.items()):
        return False
    config.update(keys)
    stored["config_json"] = json.dumps(config, sort_keys=True, default=float)
    store.rewrite_row(store_dir, stored)
    return True


def _fingerprint(vehicle_file: Path, overrides: tuple) -> dict:
    """:func:`esp_cli.suites.vehicles.fingerprint`, computed once per version of the vehicle file and
    of its tyre files (and overrides)."""
    from ..config.vehicle import tyre_path

    vehicle = vehicles.vehicle_data_for(vehicle_file, overrides)
    files = [Path(vehicle_file), *(tyre_path(vehicle_file, getattr(vehicle.tyres, a)) for a in ("front", "rear"))]
    stamps = tuple((str(p), (st := p.stat()).st_mtime_ns, st.st_size) for p in files)
    return _fingerprint_of(stamps, overrides)


@lru_cache(maxsize=256)
def _fingerprint_of(stamps: tuple, overrides: tuple) -> dict:
    return vehicles.fingerprint(Path(stamps[0][0]), overrides)


def _table_digest(spec: RunSpec) -> str | None:
    """The digest of the table a ``redesigned`` specification reads, if it exists ("" when it does
    not: the run calibrates it first, so the key is unknown); None for the other variants."""
    if spec.variant != "redesigned":
        return None
    from ..calibration import table_file

    path = table_file(spec.vehicle_file, vehicles.vehicle_data_for(spec.vehicle_file))
    return vehicles.file_digest(path) if path.is_file() else ""


def spec_key(spec: RunSpec, fingerprints: dict | None = None) -> str | None:
    """sha256 of everything the runs of ``spec`` (their ids and rows) depend on (module docstring);
    None when that is not known before it runs (its table is not calibrated yet).

    ``fingerprints``: a dict one suite's keys share, so that its vehicle files and their tyre files
    are looked at once per car, not once per specification (the resolves and stats of a tyre path
    were 1 ms a specification: a tenth of a 2-process suite's start); a suite reads its files at its
    start, as :func:`esp_cli.suites.execute.shared_preparation` does."""
    table = _table_digest(spec)
    if table == "":
        return None
    try:
        car = (str(spec.vehicle_file), spec.vehicle_overrides)
        hash(car)
    except TypeError:  # an unhashable override value: looked at for this specification alone
        car, fingerprints = None, None
    vehicle = None if fingerprints is None else fingerprints.get(car)
    if vehicle is None:
        vehicle = _fingerprint(spec.vehicle_file, spec.vehicle_overrides)
        if fingerprints is not None:
            fingerprints[car] = vehicle
    described = {}
    for f in fields(spec):
        value = getattr(spec, f.name)
        if f.name == "maneuver":
            value = value.model_dump(mode="json")
        elif isinstance(value, Path):
            value = str(value)
        described[f.name] = value
    payload = {
        "format": KEY_FORMAT,
        "spec": described,
        "vehicle": vehicle,
        "table": table,
        "version": __version__,
        "plant_step": PLANT_STEP_S,
    }
    text = json.dumps(payload, sort_keys=True, default=float)
    return "spec:" + hashlib.sha256(text.encode()).hexdigest()


class Index:
    """The store's index as one suite uses it: read once under the writer's lock, the rows of the
    specifications it knows, then what this suite ran, written back at the end."""

    def __init__(self, store_dir: Path) -> None:
        self.store_dir = store_dir
        self.data = store.read_index(store_dir)
        self.changed = False

    def rows(self, specs: list[RunSpec], keys: list[str | None]) -> dict[int, list[dict]]:
        """By position in ``specs``: the rows of each specification's runs in order, where the index
        knows its key and every run is stored whole and unchanged and none failed (plan keys
        refreshed); the others are not in the result."""
        lists, entries = self.data["lists"], self.data["runs"]
        wanted = {k: lists[key] for k, key in enumerate(keys) if key is not None and isinstance(lists.get(key), list)}
        try:
            ids = {r for run_ids in wanted.values() for r in run_ids}
            found = store.indexed_rows(self.store_dir, {r: entries[r] for r in ids if r in entries})
        except (TypeError, ValueError, OverflowError):  # an entry edited by hand: read the runs' files
            return {}
        out: dict[int, list[dict]] = {}
        for k, run_ids in wanted.items():
            if not run_ids or any(r not in found or found[r].get("status") == "failed" for r in run_ids):
                continue
            rows = []
            for run_id in run_ids:
                row = dict(found[run_id])
                if refresh_plan_keys(self.store_dir, row, specs[k], entries[run_id].get("plan")):
                    found[run_id] = row
                    self.learn([run_id])
                rows.append(row)
            out[k] = rows
        return out

    def learn(self, run_ids: list[str], key: str | None = None, written: dict | None = None) -> None:
        """Index these runs (stored whole: just written, or checked by the run that skipped them)
        and, with ``key``, that they are the runs of that specification. ``written``: entries the
        writer made as it wrote them (:func:`esp_cli.store.written_entry`), used while the files
        still carry their stamps; the other runs' files are read."""
        entries = self.data["runs"]
        for run_id in dict.fromkeys(run_ids):
            if store.index_current(self.store_dir, run_id, entries.get(run_id)):
                continue  # indexed and unchanged
            entry = (written or {}).get(run_id) or store.written_entry(self.store_dir, run_id)
            if entry is None or not store.index_current(self.store_dir, run_id, entry):
                entry = store.index_entry(self.store_dir, run_id)
            if entry is None:
                entries.pop(run_id, None)
                key = None  # a run that is not whole: the specification is not known
                continue
            entry["plan"] = _stored_plan_keys(entry["values"].get("config_json"))  # read once, not per re-run
            entries[run_id] = entry
            self.changed = True
        if key is not None and self.data["lists"].get(key) != list(run_ids):
            self.data["lists"][key] = list(run_ids)
            self.changed = True

    def save(self) -> None:
        """Write the index back if it learnt anything; a store this process may not write to (a
        read-only disk, another user's) keeps the one it has: the index is a cache."""
        if self.changed:
            try:
                store.write_index(self.store_dir, self.data)
            except OSError:
                pass
            self.changed = False
