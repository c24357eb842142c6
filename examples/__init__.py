"""Worked examples of using the benchmark from outside the package (see the README)."""
