"""Benchmarks: functions that measure and return figures; ``explorl bench ...`` prints them."""
