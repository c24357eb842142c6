"""The benchmark session's figure table (tests/benchmarks/conftest.py, shown by ``tox -e bench``)."""

from __future__ import annotations

from types import SimpleNamespace

from conftest import ROOT

BENCH_CONFTEST = ROOT / "tests" / "benchmarks" / "conftest.py"


def test_the_benchmark_session_ends_with_a_table_of_figures(pytester):
    pytester.makeconftest(BENCH_CONFTEST.read_text())
    pytester.makepyfile(test_fake_bench="""
        def test_env(benchmark):
            benchmark.pedantic(lambda: None, rounds=1, iterations=1)
            benchmark.extra_info.update({"robots": 64, "ratio_env_over_bare": 0.8812,
                                         "env_steps_per_s": 10234.0})

        def test_logging(benchmark):
            benchmark.pedantic(lambda: None, rounds=1, iterations=1)
            benchmark.extra_info.update({"slowdown": 0.036, "bytes_per_robot_step": 245.3})
    """)
    result = pytester.runpytest("--benchmark-only", "-p", "no:cacheprovider")
    result.assert_outcomes(passed=2)
    result.stdout.re_match_lines([
        r"-+ benchmark figures \(extra_info\) -+",
        r"benchmark\s+figure\s+value",
        r"test_env\s+env steps/s over a bare pybullet loop\s+0\.881",
        r"test_env\s+env steps/s\s+10234",
        r"test_env\s+robots\s+64",
        r"test_logging\s+training slowdown from logging\s+0\.036",
        r"test_logging\s+bytes per robot-step\s+245",
    ])
    lines = result.stdout.lines
    assert lines.index(next(x for x in lines if "benchmark figures" in x)) > lines.index(
        next(x for x in lines if "benchmark:" in x or "Name (time in" in x))


def test_no_table_when_no_benchmark_ran(pytester):
    pytester.makeconftest(BENCH_CONFTEST.read_text())
    pytester.makepyfile(test_plain="def test_nothing():\n    pass\n")
    result = pytester.runpytest("-p", "no:cacheprovider")
    result.assert_outcomes(passed=1)
    assert "benchmark figures" not in result.stdout.str()


def test_figure_rows_put_headlines_first():
    import importlib.util

    spec = importlib.util.spec_from_file_location("bench_conftest", BENCH_CONFTEST)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    bench = SimpleNamespace(name="test_x", extra_info={"zeta": "a", "bytes_per_robot_step": 245.0,
                                                       "slowdown": 0.0361})
    rows = module.figure_rows([bench])
    assert rows == [("test_x", "training slowdown from logging", "0.0361"),
                    ("test_x", "bytes per robot-step", "245"), ("test_x", "zeta", "a")]
    lines = module.format_table(rows)
    assert lines[0].split() == ["benchmark", "figure", "value"] and len({len(line) for line in lines}) == 1
