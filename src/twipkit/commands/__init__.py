"""Command implementations registered by :mod:`twipkit.cli` (one module per family)."""
