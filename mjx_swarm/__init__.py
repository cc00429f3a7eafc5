"""mjx_swarm: occlusion-based cooperative transport by robot swarms, batched over arenas."""

from mjx_swarm import versions as _versions

_versions.check_installed()
