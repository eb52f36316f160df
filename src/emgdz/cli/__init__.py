"""The ``emgdz`` command line (Typer): one module per command, each calling the library."""
