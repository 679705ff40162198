"""The bridge worker: serves Gymnasium environments to nsrl over stdin/stdout.

Run as ``python3 -m nsrl_gym.worker``; nsrl starts and owns these processes.

Protocol: every message, in both directions, is a frame ``u32 length`` (little
endian) followed by ``length`` payload bytes; the payload's first byte is the
opcode.  All numbers are little endian.

Requests (nsrl -> worker), answered in order, one at a time:

* ``M`` + JSON ``{"id", "kwargs", "num_envs"}``: make ``num_envs`` copies with
  ``gymnasium.make(id, **kwargs)``.  Answer ``O`` + JSON (spaces, dtype, params).
* ``R`` + ``u32 k`` + k x (``u32 env``, ``u8 has_seed``, ``u64 seed``): reset.
  Answer ``r`` + k x (obs bytes, extras).
* ``S`` + ``u32 k`` + k x ``u32 env`` + k x ``u8 autoreset`` + k actions
  (raw: ``i64`` for Discrete/MultiDiscrete elements, ``f32`` for Box).  Answer
  ``s`` + k x (``f64 reward``, ``u8 terminated``, ``u8 truncated``,
  ``u8 reset_done``, obs bytes, [final obs bytes when reset_done], extras).
  A finished sub-env whose ``autoreset`` flag is set is reset in the same step
  (Gymnasium's SAME_STEP mode, ``reset(seed=None)``): the obs is the new
  episode's first, the final obs follows it.
* ``A`` + JSON ``{"env": i or null, "name", "value"}``: set a hidden parameter
  of the unwrapped env (all envs when ``env`` is null).  Answer ``a`` + JSON.
* ``T`` + JSON ``{"env", "state"}``: set the physical state.  Answer ``t`` + obs.
* ``B`` + JSON ``{"steps", "seed"}``: time the pure-Python loop on a fresh copy
  of env 0 (random actions).  Answer ``b`` + JSON ``{"steps_per_s"}``.
* ``Q``: quit.

Observation bytes: ``uint8`` observations as one byte per element, others as
``f32`` (see ``spaces.py``).  Extras: ``u16 n`` + n x (``u8 len``, name,
``f64``): the numeric scalar entries of Gymnasium's ``info``.

Errors are answered with ``E`` + JSON ``{"kind", "message"}``, kind one of
``missing_package``, ``unknown_id``, ``unsupported_space``, ``bad_request``,
``env_error``.  Startup sends ``H`` + JSON (versions) once imports succeed.
"""

import functools
import importlib
import json
import os
import signal
import struct
import sys
import time
import traceback

U32 = struct.Struct("<I")
RESET_ITEM = struct.Struct("<IBQ")
STEP_HEAD = struct.Struct("<dBBB")
F64 = struct.Struct("<d")


@functools.lru_cache(maxsize=64)
def _struct(fmt):
    """A cached ``struct.Struct`` (batch sizes repeat every step)."""
    return struct.Struct(fmt)


def _fail_frame(out, kind, message):
    payload = b"E" + json.dumps({"kind": kind, "message": message}).encode()
    out.write(U32.pack(len(payload)) + payload)
    out.flush()


class Worker:
    """One worker process: several environments, one request at a time."""

    def __init__(self, inp, out):
        self.inp, self.out = inp, out
        self.envs, self.obs_codec, self.act_codec = [], None, None
        self.spec = None

    def send(self, payload):
        self.out.write(U32.pack(len(payload)) + payload)
        self.out.flush()

    def fail(self, kind, message):
        self.send(b"E" + json.dumps({"kind": kind, "message": message}).encode())

    def read_frame(self):
        head = self.inp.read(4)
        if len(head) < 4:
            return None
        (n,) = U32.unpack(head)
        body = self.inp.read(n)
        if len(body) < n:
            return None
        return body

    @staticmethod
    def extras(info):
        items = []
        for k, v in info.items():
            if isinstance(v, (bool, int, float, np.bool_, np.integer, np.floating)):
                name = str(k).encode()[:255]
                items.append(bytes([len(name)]) + name + F64.pack(float(v)))
        return struct.pack("<H", len(items)) + b"".join(items)

    # -- requests ---------------------------------------------------------
    def make(self, req):
        import gymnasium as gym

        from nsrl_gym import hidden, spaces

        env_id, kwargs, n = req["id"], req.get("kwargs") or {}, int(req.get("num_envs", 1))
        try:
            try:
                self.envs = [gym.make(env_id, **kwargs) for _ in range(n)]
            except gym.error.UnregisteredEnv:
                # Plug-in packages register their ids on import: import the one
                # the id's prefix names, then try again.
                plugin = next((m for p, m in PLUGINS.items() if env_id.startswith(p)), None)
                if plugin is None:
                    raise
                importlib.import_module(plugin)
                self.envs = [gym.make(env_id, **kwargs) for _ in range(n)]
        except gym.error.UnregisteredEnv as e:
            return self.fail("unknown_id", f"Gymnasium does not know the environment id '{env_id}': {e}")
        except gym.error.DependencyNotInstalled as e:
            return self.fail(
                "missing_package",
                f"{env_id} needs a package that is not installed: {e} (nsrl's python/requirements.txt "
                "pins prebuilt wheels, e.g. box2d==2.3.10: python3 -m pip install -r python/requirements.txt)",
            )
        except ModuleNotFoundError as e:
            return self.fail(
                "missing_package",
                f"{env_id} needs the Python package '{e.name}', which is not installed "
                f"(pip install {PIP_NAMES.get(e.name, e.name)})",
            )
        except Exception as e:  # noqa: BLE001 - every failure goes back to nsrl
            return self.fail("env_error", f"gymnasium.make('{env_id}', **{kwargs}) failed: {type(e).__name__}: {e}")
        e0 = self.envs[0]
        try:
            self.obs_codec = spaces.ObsCodec(e0.observation_space)
            self.act_codec = spaces.ActCodec(e0.action_space)
        except spaces.UnsupportedSpace as e:
            return self.fail("unsupported_space", f"{env_id}: {e}")
        self.spec = (env_id, kwargs)
        max_steps = e0.spec.max_episode_steps if e0.spec is not None else None
        self.send(
            b"O"
            + json.dumps(
                {
                    "obs": self.obs_codec.desc,
                    "obs_dtype": self.obs_codec.dtype,
                    "act": self.act_codec.desc,
                    "params": hidden.list_params(e0),
                    "state_dim": hidden.state_dim(e0),
                    "max_episode_steps": max_steps,
                    "unwrapped": type(e0.unwrapped).__name__,
                }
            ).encode()
        )

    def reset(self, body):
        (k,) = U32.unpack_from(body, 0)
        enc, parts = self.obs_codec.encode, [b"r"]
        for j in range(k):
            i, has_seed, seed = RESET_ITEM.unpack_from(body, 4 + j * RESET_ITEM.size)
            obs, info = self.envs[i].reset(seed=int(seed) if has_seed else None)
            parts.append(enc(obs))
            parts.append(self.extras(info))
        self.send(b"".join(parts))

    def step(self, body):
        (k,) = U32.unpack_from(body, 0)
        idx = _struct(f"<{k}I").unpack_from(body, 4)
        flags = body[4 + 4 * k : 4 + 5 * k]
        actions = self.act_codec.unpack(body, 4 + 5 * k, k)
        enc, envs, parts = self.obs_codec.encode, self.envs, [b"s"]
        for j in range(k):
            env = envs[idx[j]]
            obs, reward, term, trunc, info = env.step(actions[j])
            if flags[j] and (term or trunc):
                obs2, _ = env.reset()
                parts.append(STEP_HEAD.pack(float(reward), bool(term), bool(trunc), 1))
                parts.append(enc(obs2))
                parts.append(enc(obs))
            else:
                parts.append(STEP_HEAD.pack(float(reward), bool(term), bool(trunc), 0))
                parts.append(enc(obs))
            parts.append(self.extras(info) if info else b"\x00\x00")
        self.send(b"".join(parts))

    def set_attr(self, req):
        from nsrl_gym import hidden

        targets = self.envs if req.get("env") is None else [self.envs[int(req["env"])]]
        try:
            values = [hidden.set_param(e, req["name"], float(req["value"])) for e in targets]
        except KeyError as e:
            return self.fail("bad_request", str(e.args[0]))
        except ValueError as e:
            return self.fail("bad_request", str(e))
        self.send(b"a" + json.dumps({"value": values[0]}).encode())

    def set_state(self, req):
        from nsrl_gym import hidden

        try:
            obs = hidden.set_state(self.envs[int(req["env"])], [float(x) for x in req["state"]])
        except (NotImplementedError, RuntimeError, ValueError) as e:
            return self.fail("bad_request", str(e))
        self.send(b"t" + self.obs_codec.encode(obs))

    def bench(self, req):
        import gymnasium as gym

        env = gym.make(self.spec[0], **self.spec[1])
        env.action_space.seed(int(req["seed"]))
        env.reset(seed=int(req["seed"]))
        n, sample, step = int(req["steps"]), env.action_space.sample, env.step
        t0 = time.perf_counter()
        for _ in range(n):
            _, _, term, trunc, _ = step(sample())
            if term or trunc:
                env.reset()
        dt = time.perf_counter() - t0
        env.close()
        self.send(b"b" + json.dumps({"steps_per_s": n / dt}).encode())

    def serve(self):
        while True:
            body = self.read_frame()
            if body is None or body[:1] == b"Q":
                break
            op, rest = body[:1], body[1:]
            try:
                if op == b"S":
                    self.step(rest)
                elif op == b"R":
                    self.reset(rest)
                elif op == b"M":
                    self.make(json.loads(rest))
                elif op == b"A":
                    self.set_attr(json.loads(rest))
                elif op == b"T":
                    self.set_state(json.loads(rest))
                elif op == b"B":
                    self.bench(json.loads(rest))
                else:
                    self.fail("bad_request", f"unknown opcode {op!r}")
            except Exception as e:  # noqa: BLE001 - reported to nsrl, which stops the run
                traceback.print_exc(file=sys.stderr)
                self.fail("env_error", f"{type(e).__name__}: {e}")
        for e in self.envs:
            e.close()


# Id prefixes of packages that register their environments when imported.
PLUGINS = {"MiniGrid-": "minigrid", "BabyAI-": "minigrid", "Vizdoom": "vizdoom.gymnasium_wrapper"}

# Import names whose pip package is named differently.
PIP_NAMES = {"Box2D": "box2d==2.3.10", "minigrid": "minigrid==3.3.0", "vizdoom": "vizdoom==1.3.2",
             "omg": "omgifol==0.5.1",
             "pygame": "pygame-ce", "gymnasium": "gymnasium==1.2.2", "numpy": "numpy"}


def main():
    # Anything an environment prints, from Python or from C (ViZDoom's
    # engine), must not corrupt the protocol stream: the protocol keeps a
    # private copy of the stdout pipe and file descriptor 1 becomes stderr.
    # Ctrl-C goes to nsrl's whole process group: nsrl shuts the workers
    # down (they exit when their stdin closes), so they ignore it.
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    sys.stdout.flush()
    out = os.fdopen(os.dup(1), "wb")
    os.dup2(2, 1)
    sys.stdout = sys.stderr
    inp = sys.stdin.buffer
    global np
    try:
        import numpy as np  # noqa: F811
        import gymnasium

        import nsrl_gym  # noqa: F401 - registers nsrl's environments
    except ModuleNotFoundError as e:
        _fail_frame(out, "missing_package",
                    f"the bridge worker needs the Python package '{e.name}' "
                    f"(pip install {PIP_NAMES.get(e.name, e.name)}); python is {sys.executable}")
        return 1
    hello = {"python": sys.version.split()[0], "gymnasium": gymnasium.__version__, "numpy": np.__version__}
    payload = b"H" + json.dumps(hello).encode()
    out.write(U32.pack(len(payload)) + payload)
    out.flush()
    Worker(inp, out).serve()
    return 0


np = None

if __name__ == "__main__":
    sys.exit(main())
