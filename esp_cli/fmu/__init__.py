"""FMI 2.0 co-simulation FMUs of the ESP and of the vehicle plant (``esp export-fmu``).

Two FMUs, each a thin FMI shell around the one implementation of its model, built with
`pythonfmu <https://github.com/NTNU-IHB/PythonFMU>`_ (its prebuilt wrapper library for linux64 and
win64 calls back into Python) and checked with `fmpy <https://github.com/CATIA-Systems/FMPy>`_:

``EspController``  the ESP of one vehicle and variant (:func:`esp_cli.esp.controller.controller_step`,
                   parameters built by :func:`esp_cli.esp.params.build_controller`): inputs the
                   sensor record (``--signals ideal``) or the measured record of the car's sensors
                   (``estimated``), outputs the actuation requests and the controller's own record.
``EspPlant``       the vehicle plant with its ABS and powertrain (:func:`esp_cli.simulate.run_loop`
                   without ESP or driver, i.e. :func:`esp_cli.vehicle.plant.plant_step`) and the
                   car's sensor models (:func:`esp_cli.sensors.measure`): inputs the actuation
                   record, outputs the sensor record, the measured record and the pose.

Timing (the in-process loop's, :func:`esp_cli.simulate.run_loop`, exactly):

* the plant steps at ``PLANT_STEP_S`` (1 ms); its communication step must be a whole number of
  plant steps, with the inputs held over it. Its ``sensor.*`` outputs after ``doStep(t, h)`` are
  the record the plant published on its last 1 ms step, i.e. the values at the start of that step
  (``sensor.t = t + h - 1 ms``), which is what the in-process ESP reads; ``pose.*`` is the chassis
  state at ``t + h``, what a path-following driver reads. ``measured.*`` is refreshed at the ESP's
  sample instants ``t0 + k T_s`` (k >= 1) and held in between.
* the ESP's communication step must be its sample time ``esp.sample_time`` (any other is refused).
  Its outputs depend directly on its inputs (FMI direct feedthrough): at a communication point
  ``t0 + k T_s`` (k >= 1) the sample is computed from the inputs set there, when the outputs are
  first read after they were set, or at ``doStep`` (from the inputs held then, if none were set or
  read), and its requests hold over ``[t, t + T_s)``; inputs set again at the same point recompute
  it from the same controller state. Outputs read at a point before any input is set there are
  the previous sample's, held. There is no sample at ``t0``: the controller's first sample reads
  the record of the plant's first ``T_s`` (as in-process); before it the outputs are "no request"
  (pressures 0, no torque limit, not active) and the controller's record (yaw_rate_des, beta_des,
  m_control, v_ref, beta_est, mu_est) is NaN, as in-process.
* a master that reads the ESP's outputs after setting its inputs at the same point (the ESP
  before the plant, Gauss-Seidel) reproduces the in-process loop; one that reads all outputs,
  then sets the inputs, then steps (Jacobi) gets exactly one sample of delay: the outputs at
  point k are the sample of the inputs of point k - 1 (tests/test_fmu.py checks both).

Refusals (a step that is not the sample time, a fixed parameter set after initialisation, a
parameter the vehicle schema refuses, a diverged plant) are logged naming what and why (status
error, category ``logStatusError``; a value set through FMI is named so, without a place in the
FMU's copy of the vehicle file), and every later ``fmi2DoStep`` returns ``fmi2Discard``: the
importer sees an early end, not ``fmi2Error`` (:mod:`esp_cli.fmu.slave` says why), and reads the
reason only with logging on: pythonfmu forwards log messages only to an importer that
instantiates with ``loggingOn`` (fmpy: ``debug_logging=True``; its ``simulate_fmu`` otherwise
returns the rows up to the refusal without an exception or a message).

Run-time needs: a ``pythonfmu`` FMU contains no Python. It runs in a Python 3 (3.11 or newer) with
this package (``esp-cli``) and its dependencies installed; the FMU carries its vehicle file, the
tyre property files and (``redesigned``) the desired-value table in ``resources/``, and the
``pythonfmu`` runtime files. pythonfmu ships its wrapper library for linux64 and win64 only. A
Python host (fmpy) loads it in-process and must call :func:`esp_cli.fmu.models.preload` before
loading an FMU (fmpy's command line: a ``sitecustomize.py`` on ``PYTHONPATH`` that calls it), or
the process may abort at exit (the measurements are there); a non-Python host on Linux needs
``LD_PRELOAD=/path/to/libpython3.X.so`` of that Python, and on this machine such a host (a
minimal C master) ran the FMUs to the end but aborted at exit (heap corruption after numba code
ran; unsolved).
"""
