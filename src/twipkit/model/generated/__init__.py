"""Generated numeric model code (see twipkit.model.codegen)."""
