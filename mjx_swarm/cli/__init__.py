"""The ``mjx-swarm`` command line: run, sweep, merge, replay, render, ui, bench and figures.

``app`` builds the parser and runs a command (``main``, ``entry``); ``options`` holds what the
commands share (the scenario options generated from ``config.describe()``, the progress bar);
each other module is one command (or a family: ``sweep`` also registers ``merge`` and
``replay``) and defines ``register(subparsers)``, whose parsers set ``func(args) -> int``. The
modules below the command line (sweep, render, ui, bench, cluster, the engines) hold no argparse
and never import this package.
"""

from mjx_swarm.cli.app import build_parser, entry, main

__all__ = ["build_parser", "entry", "main"]
