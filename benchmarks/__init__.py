"""Benchmark scripts: ``python -m benchmarks.NAME [--json PATH]`` prints the figures the README quotes."""
