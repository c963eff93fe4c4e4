"""Active Efficient Coding (Lelais et al. 2019) from Python.

- `SparseCoder`: batched matching pursuit and dictionary learning (section 2.4, eqs. 1, 2, 7).
- `NaturalActorCritic`: the learner of section 2.5 (eqs. 8-14).
- `BinocularEnv` / `BinocularVectorEnv`: the binocular iCub world as Gymnasium environments
  (registered as ``aec/Binocular-v0``), with the paper's reconstruction-error reward.
- `load_run`: a trained run's configuration, metrics, tests and dictionaries as arrays.
- `render.binocular_frame`: the picture of the two eyes (left view, anaglyph, right view) that
  ``BinocularEnv(render_mode="rgb_array").render()`` returns.

The Rust crates do the work; this package is a thin binding (crates/aec-py).
"""

import gymnasium as _gym

from ._aec import NaturalActorCritic, SparseCoder, __version__
from .env import BinocularEnv, BinocularVectorEnv, config_toml, load_textures
from .run import load_run

__all__ = [
    "BinocularEnv",
    "BinocularVectorEnv",
    "NaturalActorCritic",
    "SparseCoder",
    "config_toml",
    "load_textures",
    "load_run",
]

if "aec/Binocular-v0" not in _gym.registry:
    _gym.register(
        id="aec/Binocular-v0",
        entry_point="aec.env:BinocularEnv",
        vector_entry_point="aec.env:BinocularVectorEnv",
        disable_env_checker=False,
    )
