"""nsrl_gym: the Python side of nsrl's Gymnasium bridge.

nsrl (Rust) starts ``python3 -m nsrl_gym.worker`` processes and talks to them
over stdin/stdout with a compact framed binary protocol (see ``worker.py``).
Importing this package registers nsrl's own non-stationary environments with
Gymnasium (``nsrl_gym/MiniGridNS-v0``, ``nsrl_gym/VizdoomNS-v0``); their
optional packages (minigrid, vizdoom) are imported only when one is made.
"""

try:
    import gymnasium as _gym
except ModuleNotFoundError:  # the worker reports what to pip install
    _gym = None

if _gym is not None:
    _gym.register(id="nsrl_gym/MiniGridNS-v0", entry_point="nsrl_gym.minigrid_ns:make_minigrid_ns")
    _gym.register(id="nsrl_gym/VizdoomNS-v0", entry_point="nsrl_gym.vizdoom_ns:VizdoomNSEnv")
