"""Studies over many runs: sweeps, chaos, bench, lower bounds, reports and pictures."""
