"""Speed/accuracy benchmarks; each ``bench_<topic>`` module runs with ``python -m benchmarks.bench_<topic>``."""
