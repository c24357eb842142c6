"""Throughput benchmarks (``tox -e bench``); a package, so that its conftest does not shadow tests/conftest.py."""
