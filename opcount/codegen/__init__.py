"""Stage 6, codegen: the C printer, per-joint and recursive C generation, compiling and loading it."""
