"""Exports of a design to other tools: C and Arduino firmware (:mod:`twipkit.export.firmware`)."""
