"""Command-line commands kept in their own modules and registered in :mod:`twipkit.cli`."""
