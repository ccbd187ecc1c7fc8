"""Benchmarks that print their figures: extraction, training and latency (``aisra-bench``).

May import every other package of the project and any installed library: nothing imports it.
"""
