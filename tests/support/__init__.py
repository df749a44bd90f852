"""Helpers the test folders share, on pytest's pythonpath (`from support.procs import child`)."""
