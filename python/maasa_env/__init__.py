"""The MAASA air-traffic separation environment, from Python.

Every aircraft of an en route sector is an agent choosing a speed advisory
every 12 s (0 decelerate, 1 hold, 2 accelerate) so that no pair comes
within the separation, each optimising one of the paper's reward functions
R1..R5. The simulator, observation encoder and rewards are the Rust
framework's (``agents::Env``); this package only lays them out for Python.

Two interfaces, and the framework's evaluation:

* :func:`parallel_env` — a PettingZoo ``ParallelEnv`` (one episode, dicts
  keyed by agent id ``"aircraft_<i>"``), for RLlib, BenchMARL and friends;
* :class:`VecEnv` — ``num_envs`` episodes stepped in one call with the GIL
  released, every array of a fixed shape ``(E, N, ...)`` indexed by slot
  (slot ``i`` is aircraft ``i`` of the episode), for throughput;
* :class:`Policy` — a policy trained by ``cargo xtask train``, loaded from
  its run folder or checkpoint, acting on those arrays in Rust (actions,
  their distributions and MAASA's intent predictions);
* :func:`evaluate` — test episodes of a baseline, a trained policy or your
  own Python policy, with the same episodes, figures and JSON as
  ``cargo xtask eval --json``;
* :mod:`maasa_env.network` — the network itself in NumPy or PyTorch, built
  from the description the Rust crate records of its own forward pass, on
  the weights of our checkpoints.

>>> import maasa_env
>>> env = maasa_env.parallel_env(scenario="a", max_intruders=10)
>>> obs, infos = env.reset(seed=7)
>>> obs, rewards, terms, truncs, infos = env.step({a: 1 for a in env.agents})
"""

from __future__ import annotations

import functools
import json
from typing import Any

import numpy as np
from gymnasium import spaces
from pettingzoo import ParallelEnv as _ParallelEnv

from . import _core
from ._core import INTRUDER_FEATURES, OWNSHIP_FEATURES, TEST_SEED_BASE, episode_seed

__all__ = [
    "ParallelEnv",
    "Policy",
    "evaluate",
    "VecEnv",
    "parallel_env",
    "episode_seed",
    "TEST_SEED_BASE",
    "OWNSHIP_FEATURES",
    "INTRUDER_FEATURES",
    "ACTIONS",
]

#: The advisories, by action index.
ACTIONS = ("decelerate", "hold", "accelerate")

VecEnv = _core.VecEnv


class Policy:
    """A policy trained by ``cargo xtask train``, acting in Rust.

    ``Policy.load(path)`` takes a run folder (its best weights, as
    ``cargo xtask eval`` tests them) or a checkpoint file. :meth:`act` gives
    one model's agents their advisories from batched observations;
    :meth:`act_env` the whole of a :class:`VecEnv` step. The network is the
    one ``cargo xtask eval`` runs (same distributions, bit for bit), so a
    loaded policy passed to :func:`evaluate` as a callable scores what the
    run folder scores with ``greedy=True``.

    A run folder also says what the policy was trained to see:
    ``VecEnv(scenario, intruders=p.intruders, max_intruders=p.max_intruders)``
    shows it the same.
    """

    def __init__(self, core: Any):
        self._core = core

    @classmethod
    def load(cls, path: str, precision: str = "f32", seed: int = 0) -> "Policy":
        """The policy of a run folder or checkpoint file; ``seed`` seeds its sampled advisories."""
        return cls(_core.Policy.load(str(path), precision=precision, seed=seed))

    @property
    def models(self) -> int:
        """Number of models (reward functions)."""
        return self._core.models

    @property
    def framework(self) -> str:
        """``"maasa"`` (with its intent head) or ``"d2mav-a"``."""
        return self._core.framework

    @property
    def weights(self) -> str:
        """The weights file it was loaded from."""
        return self._core.weights

    @property
    def intruders(self) -> str | None:
        """The intruder rule it was trained with (``None`` for a bare checkpoint)."""
        return self._core.intruders

    @property
    def max_intruders(self) -> int | None:
        """The intruder cap it was trained with (``None`` for a bare checkpoint)."""
        return self._core.max_intruders

    def act(self, model: int, own, intruders, mask, greedy: bool = True):
        """``(actions, probs, intent)`` for ``B`` agents of ``model``.

        ``own`` ``(B, 8)``, ``intruders`` ``(B, K, 10)``, ``mask`` ``(B, K)``;
        ``actions`` ``(B,)`` (the most likely advisory, or sampled unless
        ``greedy``), ``probs`` ``(B, 3)``, ``intent`` ``(B, K, 3)``: MAASA's
        predicted distribution of each intruder's advisory (zero at padding;
        ``None`` for D2MAV-A).
        """
        return self._core.act(
            int(model),
            np.ascontiguousarray(own, np.float32),
            np.ascontiguousarray(intruders, np.float32),
            np.ascontiguousarray(mask, bool),
            greedy,
        )

    def forward(self, model: int, own, intruders, mask):
        """``(probs, value, intent)``: the network's outputs on the same
        arrays as :meth:`act`, with the state values ``(B,)``, to check
        another runtime against (:mod:`maasa_env.network`)."""
        return self._core.forward(
            int(model),
            np.ascontiguousarray(own, np.float32),
            np.ascontiguousarray(intruders, np.float32),
            np.ascontiguousarray(mask, bool),
        )

    def __call__(self, model: int, own, intruders, mask):
        """The greedy advisories: the callable form :func:`evaluate` flies."""
        return self.act(model, own, intruders, mask)[0]

    def act_env(self, arrays: dict[str, np.ndarray], greedy: bool = True) -> dict[str, np.ndarray]:
        """One :class:`VecEnv` step's advisories, from the dict it returned.

        Returns ``actions`` ``(E, N)`` (hold where no agent acts: give it to
        ``VecEnv.step``), ``probs`` ``(E, N, 3)`` and, for MAASA, ``intent``
        ``(E, N, K, 3)``, zero where no agent acts.
        """
        active, model = arrays["active"], arrays["model"]
        e, n, k = arrays["mask"].shape
        actions = np.ones((e, n), np.int64)
        probs = np.zeros((e, n, 3), np.float32)
        intent = np.zeros((e, n, k, 3), np.float32) if self.framework == "maasa" else None
        for m in range(self.models):
            at = np.nonzero(active & (model == m))
            if len(at[0]) == 0:
                continue
            a, p, i = self.act(m, arrays["own"][at], arrays["intruders"][at], arrays["mask"][at], greedy)
            actions[at], probs[at] = a, p
            if intent is not None:
                intent[at] = i
        out = {"actions": actions, "probs": probs}
        if intent is not None:
            out["intent"] = intent
        return out


def _agent(slot: int) -> str:
    return f"aircraft_{slot}"


class ParallelEnv(_ParallelEnv):
    """One episode at a time, as PettingZoo's parallel API.

    ``possible_agents`` are ``aircraft_0 .. aircraft_{N-1}``, ``N`` the
    scenario's aircraft per episode (ids are never reused within an episode);
    an aircraft is in ``agents`` from the step it enters the sector until it
    reaches its goal or loses separation (terminated) or the episode is cut
    (truncated). Observations are ``Dict(own=Box(8), intruders=Box(K, 10),
    mask=MultiBinary(K))``: the Rust encoder's features, intruders nearest
    first, zero-padded, with ``mask`` marking the real rows. ``infos[agent]``
    has ``"model"`` (its reward function, 0-based: for a
    ``policy_mapping_fn``) and ``"intent"`` (the action each intruder of the
    observation it acted on took: MAASA's intent labels; −1 padding).

    Keyword arguments are :class:`VecEnv`'s: ``models`` (1-5, default 3),
    ``max_intruders`` (default the Rust default), ``intruders``
    (``"reachable"`` or ``"paper"``), ``los_detection`` (``"exact"`` or
    ``"intruders-at-steps"``), ``los_reward``, ``delay_reward`` (reward per
    minute of delay, <= 0; default 0, as the paper), ``max_steps``.
    """

    metadata = {"name": "maasa_v0", "render_modes": ["html"], "is_parallelizable": True}

    def __init__(self, scenario: str = "a", seed: int | None = None, render_mode: str | None = None, **kwargs: Any):
        if render_mode not in (None, "html"):
            raise ValueError(f"unknown render_mode {render_mode!r}: expected None or 'html'")
        self.render_mode = render_mode
        if seed is None:
            seed = int(np.random.SeedSequence().generate_state(1, np.uint64)[0])
        self._core = _core.VecEnv(scenario, num_envs=1, seed=seed, record=render_mode == "html", **kwargs)
        self.possible_agents = [_agent(i) for i in range(self._core.num_agents)]
        self._slot = {a: i for i, a in enumerate(self.possible_agents)}
        self.agents: list[str] = []
        self._arrays: dict[str, np.ndarray] | None = None
        k = self._core.max_intruders
        self._observation_space = spaces.Dict(
            {
                "own": spaces.Box(-np.inf, np.inf, (OWNSHIP_FEATURES,), np.float32),
                "intruders": spaces.Box(-np.inf, np.inf, (k, INTRUDER_FEATURES), np.float32),
                "mask": spaces.MultiBinary(k),
            }
        )
        self._action_space = spaces.Discrete(len(ACTIONS))

    @functools.lru_cache(maxsize=None)
    def observation_space(self, agent: str) -> spaces.Dict:
        return self._observation_space

    @functools.lru_cache(maxsize=None)
    def action_space(self, agent: str) -> spaces.Discrete:
        # One object per agent, so that seeding one agent's space leaves the others alone;
        # seeded by its slot, so that sampled actions repeat from one env to another
        # (agents join mid-episode, after PettingZoo's seeding of `agents`).
        return spaces.Discrete(len(ACTIONS), seed=self._slot[agent])

    @property
    def num_models(self) -> int:
        """Number of reward functions (models) agents are assigned to."""
        return self._core.models

    def reset(self, seed: int | None = None, options: dict | None = None):
        self._arrays = self._core.reset(seed)
        a = self._arrays
        live = np.flatnonzero(a["active"][0])
        self.agents = [self.possible_agents[i] for i in live]
        return self._observations(live), self._infos(live)

    def step(self, actions: dict[str, int]):
        if self._arrays is None:
            raise ValueError("call reset before step")
        batch = np.ones((1, self._core.num_agents), np.int64)
        for agent in self.agents:
            if agent not in actions:
                raise ValueError(f"no action for {agent}: every agent in env.agents acts each step")
            batch[0, self._slot[agent]] = int(actions[agent])
        a = self._arrays = self._core.step(batch)
        active, term, trunc = a["active"][0], a["terminated"][0], a["truncated"][0]
        acted = set(self.agents)
        live = np.flatnonzero(active | term | trunc)
        obs = self._observations(live)
        rewards = {self.possible_agents[i]: float(a["reward"][0, i]) for i in live}
        terminations = {self.possible_agents[i]: bool(term[i]) for i in live}
        truncations = {self.possible_agents[i]: bool(trunc[i]) for i in live}
        infos = self._infos(live)
        for i in live:
            if self.possible_agents[i] not in acted:
                infos[self.possible_agents[i]]["joined"] = True
        self.agents = [self.possible_agents[i] for i in np.flatnonzero(active & ~term & ~trunc)]
        return obs, rewards, terminations, truncations, infos

    def _observations(self, live: np.ndarray) -> dict[str, dict[str, np.ndarray]]:
        a = self._arrays
        return {
            self.possible_agents[i]: {
                "own": a["own"][0, i],
                "intruders": a["intruders"][0, i],
                "mask": a["mask"][0, i].astype(np.int8),
            }
            for i in live
        }

    def _infos(self, live: np.ndarray) -> dict[str, dict[str, Any]]:
        a = self._arrays
        return {self.possible_agents[i]: {"model": int(a["model"][0, i]), "intent": a["intent"][0, i]} for i in live}

    def episode_stats(self) -> dict[str, int]:
        """The current episode so far: its seed, decision steps, goals (the score) and LOS pairs."""
        if self._arrays is None:
            raise ValueError("call reset first")
        a = self._arrays
        return {k: int(a[k][0]) for k in ("seed", "steps", "score", "los_pairs")}

    def render(self) -> str | None:
        """The replay page (self-contained HTML) of the episode so far, with ``render_mode="html"``."""
        if self.render_mode is None:
            return None
        return self._core.replay_html(0)

    def close(self) -> None:
        pass


def parallel_env(scenario: str = "a", **kwargs: Any) -> ParallelEnv:
    """A :class:`ParallelEnv` over ``scenario``: a built-in case (``"a"``-``"d"``) or a sector file path."""
    return ParallelEnv(scenario, **kwargs)


def evaluate(scenario: str, policy: Any, **kwargs: Any) -> dict[str, Any]:
    """Test episodes of ``policy`` on ``scenario``, as ``cargo xtask eval --json``.

    ``policy`` is a non-learned controller's name (``"random"``, ``"hold"``,
    ``"rule"``, ``"rule-shared"``, ``"mvp"``, ``"planner"``, or
    ``"shielded-NAME"``: one under the MVP shield), a run folder written by ``cargo xtask train`` (its best weights, tested with
    the sight it was trained with), a checkpoint file, a :class:`Policy`
    (its greedy advisories, as ``eval --greedy``), or your own policy: a
    callable ``policy(model, own, intruders, mask)`` called for each model's
    agents at each decision step with ``own`` ``(B, 8)``, ``intruders``
    ``(B, K, 10)`` and ``mask`` ``(B, K)`` (as :class:`VecEnv` lays them out),
    returning ``B`` actions 0-2; it flies the same episodes and is measured
    by the same code as ours. Keyword arguments:
    ``episodes`` (200), ``seed`` (:data:`TEST_SEED_BASE`), ``models`` (3),
    ``shield`` (e.g. ``"mvp"``, ``"rule-shared"``, any controller's name as
    the fallback), ``los_detection`` (``"exact"`` or
    ``"intruders-at-steps"``), ``greedy`` (False), and for a baseline or a
    callable the sight it is given, ``intruders`` (``"reachable"``,
    ``"zones"`` or ``"paper"``) and ``max_intruders`` (a :class:`Policy`'s
    own by default; a run folder always has its own). Returns the same keys and
    numbers as the command line: ``mean_score``, ``aircraft_lost``,
    ``los_pairs``, ``min_separation_nmi``, ``mean_delay_s``, ``warnings``...
    """
    if isinstance(policy, Policy):
        # Flown with the sight it was trained with, as a run folder is, and
        # greedily by its Rust networks on every thread (not as a callable).
        for key in ("intruders", "max_intruders"):
            if kwargs.get(key) is None and getattr(policy, key) is not None:
                kwargs[key] = getattr(policy, key)
        policy = policy._core
    return json.loads(_core.evaluate(str(scenario), policy, **kwargs))
