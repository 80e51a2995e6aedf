"""Benchmarks (`frobot bench`): tooling beside the co-simulation, not part of the master."""
