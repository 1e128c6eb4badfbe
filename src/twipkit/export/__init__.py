"""Exports to other tools: a MuJoCo model (:mod:`twipkit.export.mjcf`), C and Arduino
firmware of a scenario's controller and estimator (:mod:`twipkit.export.firmware`)."""
