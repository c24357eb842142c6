"""The benchmark harness around :mod:`jailer`; importing it registers ``jailer_bench/Reach-v0`` with
Gymnasium when Gymnasium is installed (:mod:`bench.gym`)."""

from importlib.util import find_spec

if find_spec("gymnasium") is not None:
    from bench.gym import register

    register()
