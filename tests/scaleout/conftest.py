"""The process-harness fixture for every scale-out test (defined in tests/scaleout/processes.py)."""

from tests.scaleout.processes import service_processes  # noqa: F401  (a pytest fixture, used by name)
