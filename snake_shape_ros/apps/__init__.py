"""Command-line applications: demo, simulate, benchmark, robustness, plots, change_shape."""
