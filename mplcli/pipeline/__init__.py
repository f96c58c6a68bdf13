"""Pipeline layer: state sets, reductions, Monte Carlo campaigns and their Parquet files.

Sits above the deck language and the engine (it may import them) and below the click
commands and plots (it never imports those).
"""
