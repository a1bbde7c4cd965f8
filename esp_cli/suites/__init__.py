"""Suites: from maneuver and suite files to runs in the results store.

=================  =======================================================================
module             job
=================  =======================================================================
``spec``           a run specification, and resolving maneuver files and variants
``plan``           a maneuver or suite file -> specifications (grids, ESP grids, Monte Carlo)
``vehicles``       the simulated and the nominal car of a specification, their fingerprints
``ids``            content-hash run ids (pure: the table digest is passed in)
``execute``        one specification: prepared once, run by its maneuver type, stored
``backends``       where specifications run: serially, in processes, on Dask
``command``        ``esp run``: plan, run on a back end, the terminal's KPI table
=================  =======================================================================
"""

from .command import kpi_table, run_target
from .execute import RunResult, execute, prepare, spec_run_id, validate_spec
from .plan import plan
from .spec import RunSpec, is_suite, load_maneuver, resolve_maneuver

__all__ = [
    "RunResult",
    "RunSpec",
    "execute",
    "is_suite",
    "kpi_table",
    "load_maneuver",
    "plan",
    "prepare",
    "resolve_maneuver",
    "run_target",
    "spec_run_id",
    "validate_spec",
]
