"""The files users write: robot, scenario and sweep schemas declared once, and the one
assembly from a validated scenario to the engine's inputs.

* :mod:`twipkit.config.fields` -- value types (numbers with bounds and units, angles such as
  ``"30deg"``, per-robot lists), the one number check of every file;
* :mod:`twipkit.config.robot`, :mod:`twipkit.config.scenario`, :mod:`twipkit.config.sweep`
  -- the three schemas (pydantic models; unknown keys refused);
* :mod:`twipkit.config.messages` -- a validation error as one line naming the file and the
  key as the user wrote it (``[body] mass``, ``[[disturbance]] 2 start``);
* :mod:`twipkit.config.export` -- JSON Schema files (``twip schema``) and the key reference
  (docs/reference);
* :mod:`twipkit.config.assembly` -- a validated scenario (plus a sweep's overrides) to the
  engine's inputs: model, plant parameters, controller, sensors, estimator, actuator,
  disturbances, reference, x0; the noise-seeding contract.

Layers: the schema modules depend only on :mod:`twipkit.errors` and :mod:`twipkit.names`
(``twipkit.params`` reads robot files with them); only :mod:`twipkit.config.assembly`
imports the model, control and sim layers, and nothing below it imports the assembly.
This ``__init__`` imports nothing, so reading a schema never loads the engine.
"""
