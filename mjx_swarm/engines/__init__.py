"""The engines that step a prepared batch of arenas, and the pieces they share.

- ``step``: one arena's control step (controller + metrics), pure JAX.
- ``batch``: ``prepare`` (scenarios and seeds -> models, params, start states) and ``Result``.
- ``pool``: slots refilled as trials end, checkpoints of trials in flight, safe interrupts.
- ``mujoco``: MuJoCo's C engine on a CPU thread pool, the controller vmapped between steps.
- ``mjx``: MJX (JAX backend), jitted and vmapped over arenas, with the pool loop shared by both
  MJX implementations.
- ``warp``: MJX's Warp backend (MuJoCo Warp), the GPU engine.

``rollout.run`` picks one by name (``config.BACKENDS``).
"""
