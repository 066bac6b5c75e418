"""The tasks' environments, one module per task. Imported lazily through string entry points."""
