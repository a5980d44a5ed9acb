"""`python -m opcount` runs the command line."""

from .entry import main

main()
