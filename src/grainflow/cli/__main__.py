"""``python -m grainflow.cli``: the command line."""

from grainflow.cli import entry

entry()
