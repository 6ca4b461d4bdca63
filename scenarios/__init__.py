"""Concrete problems: the benchmark functions and the obstacle scenarios."""

from ._functions import BENCHMARKS, BenchmarkFunction, benchmark

__all__ = ["BENCHMARKS", "BenchmarkFunction", "benchmark"]
