"""The ``explorl`` command line (Typer)."""
