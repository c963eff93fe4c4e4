"""The binocular iCub world of Lelais et al. (2019) as Gymnasium environments.

`BinocularEnv` is one world; `BinocularVectorEnv` steps N worlds in Rust threads (Gymnasium's
vector conventions, next-step autoreset). An episode is one training interval of section 2.6
(a texture, a stimulus distance and velocities, a fixation distance, drawn as the training
protocol draws them); it ends truncated after `interval` steps (40 in the paper). The reward is
the paper's: minus the sparse coders' reconstruction error of the new frame, summed over the
scales (the coders learn from every frame unless `learn=False`), so a Python agent trained on
it faces the task the AEC agent solves.
"""

from __future__ import annotations

import os
from typing import Any, Mapping, Optional, Sequence

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from . import _aec
from .render import binocular_frame

__all__ = ["BinocularEnv", "BinocularVectorEnv", "config_toml", "load_textures"]

_REWARDS = ("aec", "ground_truth")
_ACTION_TYPES = ("discrete", "continuous")


def _toml_value(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, (int, np.integer)):
        return str(int(value))
    if isinstance(value, (float, np.floating)):
        return repr(float(value))
    if isinstance(value, (str, os.PathLike)):
        text = os.fspath(value)
        return '"' + text.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(_toml_value(v) for v in value) + "]"
    raise ValueError(f"cannot write {value!r} ({type(value).__name__}) as a TOML value")


def config_toml(
    config: Optional[os.PathLike | str] = None,
    overrides: Optional[Mapping[str, Any]] = None,
    run: Optional[os.PathLike | str] = None,
    textures: Optional[os.PathLike | str] = None,
    preset: Optional[str] = None,
) -> str:
    """The checked configuration (TOML) an environment of these arguments runs.

    `config` is a configuration file (default: the paper's values), or `run` a trained run
    directory (its configuration), or `preset` a configuration built into the library
    (``"paper"``, ``"tiny"``: trains in a second, as `aec config --preset tiny`); `overrides` maps dotted keys to values, as `aec study run
    --set` (``{"training.interval": 20}``); `textures` a folder of photographs (default: the
    embedded procedural textures).
    """
    assignments = []
    for key, value in (overrides or {}).items():
        try:
            assignments.append(f"{key}={_toml_value(value)}")
        except ValueError as error:
            raise ValueError(f"override {key}: {error}") from None
    if textures is not None:
        assignments.append(f"textures.folder={_toml_value(os.path.abspath(textures))}")
    return _aec.resolve_config(
        None if config is None else os.fspath(config),
        assignments,
        None if run is None else os.fspath(run),
        preset,
    )


def load_textures(config=None, overrides=None, run=None, textures=None) -> dict:
    """The textures a run of this configuration trains and tests on (arguments as `config_toml`).

    A dict with ``train`` and ``test`` (lists of float32 ``(height, width)`` arrays in [0, 1]),
    ``train_names``, ``test_names`` and ``background``.
    """
    return _aec.load_textures(config_toml(config, overrides, run, textures))


class _Worlds:
    """What both environments share: the native worlds, the spaces, the action mapping."""

    def __init__(
        self,
        num_envs: int,
        config,
        overrides,
        run,
        textures,
        action_type: str,
        whitened: bool,
        patches: bool,
        features: bool,
        learn: bool,
        reward: str,
    ):
        if action_type not in _ACTION_TYPES:
            raise ValueError(f"action_type {action_type!r} is not one of {_ACTION_TYPES}")
        if reward not in _REWARDS:
            raise ValueError(f"reward {reward!r} is not one of {_REWARDS}")
        self.toml = config_toml(config, overrides, run, textures)
        self.native = _aec.BinocularWorlds(
            # Seed 0 until the first seeded reset reseeds the worlds.
            self.toml, num_envs, 0, learn, None if run is None else os.fspath(run)
        )
        self.options = dict(whitened=whitened, patches=patches, features=features)
        self.reward = reward
        self.action_type = action_type
        self.joints = [name for name, _ in self.native.action_sets()]
        self.action_values = [
            np.asarray(values, dtype=np.float64) for _, values in self.native.action_sets()
        ]
        view = self.native.view
        low, high = (-np.inf, np.inf) if whitened else (0.0, 1.0)
        obs = {
            "left": spaces.Box(low, high, (view, view), np.float32),
            "right": spaces.Box(low, high, (view, view), np.float32),
        }
        if patches:
            for name, count, dim in self.native.scales():
                obs[f"patches_{name}"] = spaces.Box(-np.inf, np.inf, (count, dim), np.float32)
        if features:
            obs["features"] = spaces.Box(0.0, np.inf, (self.native.n_features,), np.float32)
        self.observation_space = spaces.Dict(obs)
        if action_type == "discrete":
            self.action_space = spaces.MultiDiscrete([len(v) for v in self.action_values])
        else:
            self.action_space = spaces.Box(
                np.array([v.min() for v in self.action_values], dtype=np.float32),
                np.array([v.max() for v in self.action_values], dtype=np.float32),
                dtype=np.float32,
            )

    def commands(self, actions: np.ndarray, n: int) -> np.ndarray:
        """`(n, joints)` joint changes (deg, deg/s^2) from actions of the action space."""
        actions = np.asarray(actions)
        if actions.size != n * len(self.joints):
            raise ValueError(
                f"expected {n} x {len(self.joints)} actions (joints {self.joints}), got shape {actions.shape}"
            )
        actions = actions.reshape(n, len(self.joints))
        if self.action_type == "discrete":
            if not np.issubdtype(actions.dtype, np.integer):
                raise ValueError(f"discrete actions must be integers, got dtype {actions.dtype}")
            out = np.empty((n, len(self.joints)), dtype=np.float64)
            for k, values in enumerate(self.action_values):
                index = actions[:, k]
                if np.any(index < 0) or np.any(index >= len(values)):
                    raise ValueError(
                        f"{self.joints[k]} action {index} outside 0..{len(values) - 1}"
                    )
                out[:, k] = values[index]
            return out
        out = np.asarray(actions, dtype=np.float64)
        if not np.all(np.isfinite(out)):
            raise ValueError("continuous actions must be finite")
        return np.clip(out, self.action_space.low, self.action_space.high)

    def observations(self) -> dict:
        return dict(self.native.observations(**self.options))

    def greedy(self) -> np.ndarray:
        """Every world's greedy actions (the native `greedy_actions`), as actions of the space."""
        indices = self.native.greedy_actions()
        if self.action_type == "discrete":
            return indices
        values = [values[indices[:, k]] for k, values in enumerate(self.action_values)]
        return np.stack(values, axis=1).astype(np.float32)

    def rewards(self, status: dict) -> np.ndarray:
        if self.reward == "aec":
            return status["reward"]
        return -(
            np.abs(status["vergence_error"])
            + np.abs(status["pan_error"])
            + np.abs(status["tilt_error"])
        )


# What `info` holds: scalars per world, then arrays per world (`aec_reward` is `reward`).
_INFO_SCALARS = (
    "vergence_error", "pan_error", "tilt_error", "object_distance", "azimuth_error",
    "elevation_error", "vergence", "gaze_reset", "step",
)
_INFO_ARRAYS = ("reconstruction_errors", "vergence_headroom")


def _infos(status: dict) -> dict:
    """The infos of all worlds (the vector environment's)."""
    infos = {key: status[key] for key in _INFO_SCALARS + _INFO_ARRAYS}
    infos["aec_reward"] = status["reward"]
    return infos


def _info(status: dict, i: int) -> dict:
    """The info of world `i`, as Python scalars and its own arrays."""
    info = {key: status[key][i].item() for key in _INFO_SCALARS}
    info.update({key: status[key][i].copy() for key in _INFO_ARRAYS})
    info["aec_reward"] = status["reward"][i].item()
    return info


class BinocularEnv(gym.Env):
    """The iCub world of the paper: two eyes on a moving textured plane (section 2.6).

    Observations (a dict): ``left`` and ``right``, the two 160 x 160 views (float32 in [0, 1],
    or whitened with ``whitened=True``); with ``patches=True`` each scale's binocular
    spatio-temporal patches ``patches_coarse`` (49 x 256) and ``patches_fine`` (225 x 256); with
    ``features=True`` the AEC state (per atom the mean squared coefficient, 1200 values).

    Actions: ``action_type="discrete"`` (MultiDiscrete, one index per joint into the paper's
    action sets: vergence changes in deg, pan and tilt accelerations in deg/s^2) or
    ``"continuous"`` (a Box over the same ranges).

    Reward: ``"aec"`` (minus the coders' reconstruction error, the paper's) or
    ``"ground_truth"`` (minus |vergence error| + |pan error| + |tilt error|, a supervised
    baseline). ``info`` holds the ground truth (``vergence_error`` deg, ``pan_error`` and
    ``tilt_error`` deg/iteration, ...) and ``gaze_reset`` (a joint left its range; the world
    reset the gaze and the episode goes on, as in training).

    ``reset(options=...)`` can fix the interval's ``texture``, ``stimulus_distance``,
    ``fixation_distance``, ``azimuth_velocity``, ``elevation_velocity``, ``depth_velocity``.
    A seeded reset reseeds the world, the coders' initial dictionaries and the interval draws
    exactly as ``aec train --seed`` does.

    ``run=`` starts the agent from a trained run (its configuration, coders and learner);
    `greedy_action` is then what that agent does in ``aec test``. ``render_mode="rgb_array"``:
    `render` returns the left view, the red/cyan anaglyph and the right view side by side, the
    scales' windows outlined (`aec.render.binocular_frame`).
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 10}

    def __init__(
        self,
        config: Optional[os.PathLike | str] = None,
        overrides: Optional[Mapping[str, Any]] = None,
        run: Optional[os.PathLike | str] = None,
        textures: Optional[os.PathLike | str] = None,
        action_type: str = "discrete",
        whitened: bool = False,
        patches: bool = False,
        features: bool = False,
        learn: bool = True,
        reward: str = "aec",
        render_mode: Optional[str] = None,
    ):
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode {render_mode!r} is not one of {self.metadata['render_modes']}")
        self.render_mode = render_mode
        self._worlds = _Worlds(
            1, config, overrides, run, textures, action_type, whitened, patches, features,
            learn, reward,
        )
        self.observation_space = self._worlds.observation_space
        self.action_space = self._worlds.action_space
        self.config_toml = self._worlds.toml
        self.joints = self._worlds.joints
        self.interval = self._worlds.native.interval
        self.action_values = self._worlds.action_values
        # Per scale (name, x, y, side): its window in the view, px.
        self.windows = [tuple(w) for w in self._worlds.native.windows()]
        self._views = None

    def _observe(self):
        obs = {key: value[0] for key, value in self._worlds.observations().items()}
        status = self._worlds.native.status()
        if self.render_mode is not None:
            self._views = self._worlds.native.observations()
        return obs, status

    def reset(self, *, seed: Optional[int] = None, options: Optional[dict] = None):
        super().reset(seed=seed)
        if seed is not None and seed < 0:
            raise ValueError(f"seed must be non-negative, got {seed}")
        self._worlds.native.reset([seed], None, options)
        obs, status = self._observe()
        return obs, _info(status, 0)

    def step(self, action):
        commands = self._worlds.commands(action, 1)
        self._worlds.native.step(commands, None)
        obs, status = self._observe()
        reward = float(self._worlds.rewards(status)[0])
        return obs, reward, False, bool(status["truncated"][0]), _info(status, 0)

    def greedy_action(self) -> np.ndarray:
        """The action the agent takes now in testing (``aec test``), for the last observation.

        Each actor's most preferred action (the argmax of eq. 11's logits) for the current
        state: the features, minus the model's running feature mean when the configuration
        centres them (``agent.feature_centering``), the vergence actor choosing only changes
        that keep the vergence within its joint range (``agent.vergence_mask``). Nothing
        learns. With ``run=`` the learner is the trained run's; without, the seed's untrained
        one (test point 0). An action of `action_space`: indices (int64, one per joint) or,
        with ``action_type="continuous"``, the chosen changes. A run of the random control
        (``agent.policy = "random"``) has no greedy action: ``ValueError``.
        """
        return self._worlds.greedy()[0]

    def render(self):
        """The frame of the last observation (``render_mode="rgb_array"``): uint8
        ``(view, 3 view, 3)``, the left view, the red/cyan anaglyph and the right view, the
        fine window outlined in yellow and the coarse in cyan (`aec.render.binocular_frame`)."""
        if self.render_mode != "rgb_array" or self._views is None:
            return None
        return binocular_frame(self._views["left"][0], self._views["right"][0], self.windows)


class BinocularVectorEnv(VectorEnv):
    """`num_envs` `BinocularEnv` worlds stepped in parallel in Rust threads (one call per step).

    Gymnasium vector conventions: batched observations and infos, next-step autoreset (the
    step after a truncation starts a new interval in that world and ignores its action). A
    seed ``s`` seeds world ``i`` with ``s + i``. Arguments as `BinocularEnv`.
    """

    metadata = {"autoreset_mode": AutoresetMode.NEXT_STEP, "render_modes": []}

    def __init__(
        self,
        num_envs: int = 2,
        config: Optional[os.PathLike | str] = None,
        overrides: Optional[Mapping[str, Any]] = None,
        run: Optional[os.PathLike | str] = None,
        textures: Optional[os.PathLike | str] = None,
        action_type: str = "discrete",
        whitened: bool = False,
        patches: bool = False,
        features: bool = False,
        learn: bool = True,
        reward: str = "aec",
    ):
        self._worlds = _Worlds(
            num_envs, config, overrides, run, textures, action_type, whitened, patches,
            features, learn, reward,
        )
        self.num_envs = num_envs
        self.single_observation_space = self._worlds.observation_space
        self.single_action_space = self._worlds.action_space
        self.observation_space = batch_space(self.single_observation_space, num_envs)
        self.action_space = batch_space(self.single_action_space, num_envs)
        self.config_toml = self._worlds.toml
        self._autoreset = np.zeros(num_envs, dtype=bool)

    def reset(self, *, seed: Optional[int | Sequence[Optional[int]]] = None, options: Optional[dict] = None):
        super().reset(seed=seed)
        if seed is None:
            seeds = [None] * self.num_envs
        elif isinstance(seed, (int, np.integer)):
            seeds = [int(seed) + i for i in range(self.num_envs)]
        else:
            seeds = list(seed)
        self._worlds.native.reset(seeds, None, options)
        self._autoreset[:] = False
        status = self._worlds.native.status()
        return self._worlds.observations(), _infos(status)

    def greedy_actions(self) -> np.ndarray:
        """Every world's `BinocularEnv.greedy_action`, batched: ``(num_envs, joints)``."""
        return self._worlds.greedy()

    def step(self, actions):
        commands = self._worlds.commands(actions, self.num_envs)
        reset = self._autoreset.copy()
        self._worlds.native.step(commands, list(reset))
        status = self._worlds.native.status()
        rewards = np.where(reset, 0.0, self._worlds.rewards(status))
        terminations = np.zeros(self.num_envs, dtype=bool)
        truncations = status["truncated"] & ~reset
        self._autoreset = truncations.copy()
        return self._worlds.observations(), rewards, terminations, truncations, _infos(status)
