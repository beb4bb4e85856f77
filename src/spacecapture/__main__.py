"""``python -m spacecapture``: the command line."""

from .cli import main

main()
