"""Stage 2, dynamics: derivations that produce a `Program` of named quantities, and its evaluation."""
