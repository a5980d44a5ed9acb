"""Stage 4, analysis: per-joint tables, sweeps over N, cost-model fits, form comparisons."""
