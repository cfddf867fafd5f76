"""RLlib multi-agent PPO on maasa_env: one policy per reward function.

The paper's heterogeneous setup (section III, Table I) trained in Python on
Ray, on a laptop or a cluster:

    python python/examples/rllib_maasa.py --scenario a --iterations 5 --env-runners 1
    # on a Ray cluster (after `ray start --head` here and `ray start --address=HEAD:6379` on the others):
    python python/examples/rllib_maasa.py --address auto --env-runners 74 --iterations 2000

Each aircraft is an agent; an aircraft of reward function m (its
``infos["model"]``) is flown by policy ``R{m+1}``. RLlib needs an agent's
policy when the agent first appears, before any info, so this wrapper names
each agent after its model (``aircraft_7_m2``): the mapping reads the id.

Settings from Table I: learning rate 1e-4, γ 0.99, λ 0.95, clip ε 0.4,
entropy β 1e-4; one episode per env runner per update, as the authors'
75 workers. What differs from the paper: the network is RLlib's default
MLP (two 256-unit layers) on the flattened, padded observation, not the
paper's attention network or intent head: this example shows the
distributed setup, the Rust framework (``cargo xtask train``) the method.
"""

from __future__ import annotations

import argparse
import json
import time

import gymnasium as gym
import numpy as np
import ray
from ray.rllib.algorithms.ppo import PPOConfig
from ray.rllib.callbacks.callbacks import RLlibCallback
from ray.rllib.core.rl_module.default_model_config import DefaultModelConfig
from ray.rllib.core.rl_module.multi_rl_module import MultiRLModuleSpec
from ray.rllib.core.rl_module.rl_module import RLModuleSpec
from ray.rllib.env.multi_agent_env import MultiAgentEnv
from ray.tune.registry import register_env

import maasa_env


class MaasaMultiAgentEnv(MultiAgentEnv):
    """maasa_env's ParallelEnv as an RLlib MultiAgentEnv, agents named after their model."""

    def __init__(self, config: dict | None = None):
        super().__init__()
        config = dict(config or {})
        self.env = maasa_env.parallel_env(
            config.pop("scenario", "a"), max_intruders=config.pop("max_intruders", 10), **config
        )
        self.models = self.env.num_models
        self.possible_agents = [f"{a}_m{m}" for a in self.env.possible_agents for m in range(self.models)]
        self.agents = []
        inner = self.env.observation_space(self.env.possible_agents[0])
        self._inner = inner
        size = gym.spaces.flatdim(inner)
        box = gym.spaces.Box(-np.inf, np.inf, (size,), np.float32)
        self.observation_spaces = {a: box for a in self.possible_agents}
        self.action_spaces = {a: gym.spaces.Discrete(3) for a in self.possible_agents}
        self._name: dict[str, str] = {}

    def _flat(self, obs):
        return np.concatenate([obs["own"], obs["intruders"].ravel(), obs["mask"].astype(np.float32)]).astype(
            np.float32
        )

    def _rename(self, d: dict, infos: dict) -> dict:
        out = {}
        for a, v in d.items():
            if a not in self._name:
                self._name[a] = f"{a}_m{infos[a]['model']}"
            out[self._name[a]] = v
        return out

    def reset(self, *, seed=None, options=None):
        self._name = {}
        obs, infos = self.env.reset(seed=seed, options=options)
        obs = self._rename({a: self._flat(o) for a, o in obs.items()}, infos)
        self.agents = [self._name[a] for a in self.env.agents]
        return obs, self._rename({a: {} for a in infos}, infos)

    def step(self, actions):
        inner = {a: actions[self._name[a]] for a in self.env.agents}
        obs, rewards, terms, truncs, infos = self.env.step(inner)
        r = lambda d: self._rename(d, infos)  # noqa: E731
        obs = r({a: self._flat(o) for a, o in obs.items()})
        terms, truncs = r(terms), r(truncs)
        terms["__all__"] = not self.env.agents and all(terms.values())
        truncs["__all__"] = not self.env.agents and not terms["__all__"]
        self.agents = [self._name[a] for a in self.env.agents]
        return obs, r(rewards), terms, truncs, r({a: {} for a in infos})


def policy_of(agent_id: str, *args, **kwargs) -> str:
    return f"R{int(agent_id.rsplit('_m', 1)[1]) + 1}"


class Score(RLlibCallback):
    """Logs the paper's score (aircraft that reached their goal) of each episode.

    An aircraft's last reward tells how it ended: a loss of separation pays
    the LOS reward (−1 by default, with the action and time penalties, so
    ≤ −1), a goal at most α + ψ + ν in magnitude.
    """

    def on_episode_end(self, *, episode, metrics_logger, prev_episode_chunks=None, **kwargs):
        last = {}
        for chunk in [*(prev_episode_chunks or []), episode]:  # an episode can span sampling rounds
            for agent, single in chunk.agent_episodes.items():
                r = single.get_rewards()
                if len(r):
                    last[agent] = r[-1]
        score = sum(1 for r in last.values() if r > -0.5)
        metrics_logger.log_value("score", score, reduce="mean", window=150)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--scenario", default="a")
    p.add_argument("--models", type=int, default=3)
    p.add_argument("--iterations", type=int, default=5)
    p.add_argument("--env-runners", type=int, default=1, help="Ray workers playing episodes (the paper: 75)")
    p.add_argument("--address", default=None, help="Ray cluster address (`auto` inside a cluster); default: local")
    p.add_argument("--seed", type=int, default=1)
    p.add_argument("--out", default=None, help="write one JSON line per iteration here")
    args = p.parse_args()

    ray.init(address=args.address)
    register_env("maasa", lambda cfg: MaasaMultiAgentEnv(cfg))
    env_config = {"scenario": args.scenario, "models": args.models}
    policies = {f"R{m + 1}" for m in range(args.models)}
    # About one episode a runner per update, as the authors' workers (case A: ~700 decision steps).
    steps_per_episode = 700
    config = (
        PPOConfig()
        .environment("maasa", env_config=env_config)
        .env_runners(num_env_runners=args.env_runners, rollout_fragment_length="auto", sample_timeout_s=1800)
        .callbacks(Score)
        .multi_agent(policies=policies, policy_mapping_fn=policy_of)
        .rl_module(
            rl_module_spec=MultiRLModuleSpec(
                rl_module_specs={
                    pid: RLModuleSpec(model_config=DefaultModelConfig(fcnet_hiddens=[256, 256])) for pid in policies
                }
            )
        )
        .training(
            lr=1e-4,
            gamma=0.99,
            lambda_=0.95,
            clip_param=0.4,
            entropy_coeff=1e-4,
            train_batch_size_per_learner=steps_per_episode * max(args.env_runners, 1),
            minibatch_size=512,
            num_epochs=8,
        )
        .debugging(seed=args.seed)
    )
    algo = config.build_algo()
    out = open(args.out, "w") if args.out else None
    for i in range(args.iterations):
        t = time.perf_counter()
        result = algo.train()
        seconds = time.perf_counter() - t
        runners = result.get("env_runners", {})
        env_steps = float(runners.get("num_env_steps_sampled") or 0)
        line = {
            "iteration": i + 1,
            "seconds": round(seconds, 2),
            "episodes": runners.get("num_episodes"),
            "score_mean_150": runners.get("score"),
            "env_steps": env_steps,
            "env_steps_per_s": round(env_steps / seconds, 1),
        }
        print(json.dumps(line, default=str), flush=True)
        if out:
            out.write(json.dumps(line, default=str) + "\n")
    algo.stop()
    ray.shutdown()


if __name__ == "__main__":
    main()
