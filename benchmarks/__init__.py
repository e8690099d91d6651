"""hrsm benchmark suite: ``make bench`` or ``python -m benchmarks [--quick]``."""
