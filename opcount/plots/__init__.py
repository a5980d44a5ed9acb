"""Stage 8, plots: every figure (matplotlib, Agg backend, atomic saves)."""
