"""``twip`` sub-commands kept in their own modules; each has ``register(app, cli_errors, out)``
which :mod:`twipkit.cli` calls (so cli.py stays thin and merges stay easy)."""
