"""Training, evaluation and benchmark binaries of dexdlo_suite."""
