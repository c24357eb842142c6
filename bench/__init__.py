"""jailer-bench: the harness around :mod:`jailer` (suites, runner, evaluation, tables, CLI)."""
