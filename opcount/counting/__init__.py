"""Stage 3, counting: exact operation counts over any `Program`, per controller of each form."""
