"""The built-in maneuver types, one module each; every module here registers itself with
:mod:`esp_cli.maneuvers.registry` when the registry first loads (adding a file adds a type)."""
