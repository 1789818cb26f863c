"""Command-line entry points: run, table2, bench."""
