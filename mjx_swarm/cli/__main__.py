"""``python -m mjx_swarm.cli``: the ``mjx-swarm`` program."""

from mjx_swarm.cli.app import entry

entry()
