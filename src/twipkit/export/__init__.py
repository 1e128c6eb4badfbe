"""Exporting a robot to other tools: a MuJoCo model (:mod:`twipkit.export.mjcf`)."""
