"""Stage 1, model: what is being controlled and its numbers (the paper's planar arm; validation)."""
