"""nsrl_gym: the Python side of nsrl's Gymnasium bridge.

nsrl (Rust) starts ``python3 -m nsrl_gym.worker`` processes and talks to them
over stdin/stdout with a compact framed binary protocol (see ``worker.py``).
Importing this package registers nsrl's own non-stationary environments with
Gymnasium (``nsrl_gym/MiniGridNS-v0``, ``nsrl_gym/VizdoomNS-v0``); their
optional packages (minigrid, vizdoom) are imported only when one is made.
"""

import gymnasium as _gym

_gym.register(id="nsrl_gym/MiniGridNS-v0", entry_point="nsrl_gym.minigrid_ns:make_minigrid_ns")
_gym.register(id="nsrl_gym/VizdoomNS-v0", entry_point="nsrl_gym.vizdoom_ns:VizdoomNSEnv")
