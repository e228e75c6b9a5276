"""Command-line programs of dexdlo_suite: training, evaluation, rendering."""
