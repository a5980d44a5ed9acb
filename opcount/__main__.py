"""`python -m opcount` runs the command line."""

from .cli import main

main()
