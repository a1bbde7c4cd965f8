"""Run ids: a content hash of everything a run's result depends on (DESIGN §7), so the same run
is never done twice. Pure: the desired-value table's digest is passed in as data; computing an
id never calibrates, loads a table or simulates."""

from __future__ import annotations

import hashlib
import json

from .. import __version__
from ..constants import PLANT_STEP_S
from .spec import RunSpec


def run_id(spec: RunSpec, details: dict, vehicle_print: dict, table_digest: str | None) -> str:
    """The id of one run of ``spec``: the vehicle's fingerprint (without its esp section for
    ``none``), the resolved maneuver, the variant and its overrides, the run's own ``details``
    (amplitude, direction, ...), the table the redesigned ESP reads, the version and the step."""
    payload = {
        "table": table_digest if spec.variant == "redesigned" else None,
        "vehicle": vehicle_print,
        "maneuver": spec.maneuver.model_dump(mode="json"),
        "variant": spec.variant,
        "esp_overrides": list(spec.esp_overrides),
        "details": details,
        "version": __version__,
        "plant_step": PLANT_STEP_S,
    }
    text = json.dumps(payload, sort_keys=True, default=float)
    return hashlib.sha256(text.encode()).hexdigest()[:20]
