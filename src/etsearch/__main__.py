"""``python -m etsearch`` runs the command line."""

from etsearch.cli import main

main()
