"""RLlib multi-agent PPO on maasa_env with the paper's network: one policy per reward function.

The paper's heterogeneous setup (section III, Table I) trained in Python on
Ray, on a laptop or a cluster, with the network of ``cargo xtask train``:

    python python/examples/rllib_maasa.py --scenario a --episodes 500 --out rllib-a.jsonl
    # the saved weights flown by RLlib's own runner, without training:
    python python/examples/rllib_maasa.py --scenario a --fly a-maasa-s1.safetensors --episodes 12
    # D2MAV-A (no intent head), or the authors' attention form:
    python python/examples/rllib_maasa.py --framework d2mav-a --attention authors --episodes 40
    # on a Ray cluster (after `ray start --head` here and `ray start --address=HEAD:6379` on the others):
    python python/examples/rllib_maasa.py --address auto --env-runners 74 --episodes 20000

The network is ``maasa_env.network.torch_module``: the PyTorch form of the
Rust network, built from the program the Rust crate records
(``learning::program``), so the two cannot drift apart. Each policy is an
RLModule (``PaperNetworkModule``) over it; at the end each policy's
weights are saved as our checkpoint (``--save``), which ``cargo xtask eval
--policy`` and ``maasa_env.Policy.load`` fly.

MAASA's intent head is trained jointly, as in Rust: its labels (the action
each intruder of an observation took, ``infos["intent"]``, −1 padding) are
put in the train batch by a learner connector (``IntentLabels``), and
``IntentPPOLearner`` adds their mean cross-entropy (times ``intent_coef``,
the paper's 1) to RLlib's PPO loss.

Each aircraft is an agent; an aircraft of reward function m is flown by
policy ``R{m+1}``. RLlib needs an agent's policy when the agent first
appears, before any info, so this wrapper names each agent after its model
(``aircraft_7_m2``): the mapping reads the id.

Settings are the Rust preset ``tuned`` (``learning::Preset::Tuned``): learning
rate 1e-3 annealed linearly to 0, γ 0.99, λ 0.95, clip 0.4, entropy 1e-4,
value coefficient 1 and no value clipping, 2 epochs of minibatch 256, about
4 episodes an update, the LOS reward −5, gradient norm 0.5, orthogonal
initialisation. Where
RLlib differs (documented, not changed here): advantages are normalised
over the whole update, not per minibatch; the learning rate anneals by
environment steps, not episodes; an update plays one whole episode in
each of ``--envs`` environments stepped together.
"""

from __future__ import annotations

import argparse
import json
import os
import time
from typing import Any

import gymnasium as gym
import numpy as np
import ray
import torch
from ray.rllib.algorithms.ppo import PPOConfig
from ray.rllib.algorithms.ppo.torch.ppo_torch_learner import PPOTorchLearner
from ray.rllib.callbacks.callbacks import RLlibCallback
from ray.rllib.connectors.connector_v2 import ConnectorV2
from ray.rllib.core.columns import Columns
from ray.rllib.core.rl_module.apis import ValueFunctionAPI
from ray.rllib.core.rl_module.multi_rl_module import MultiRLModuleSpec
from ray.rllib.core.rl_module.rl_module import RLModuleSpec
from ray.rllib.core.rl_module.torch import TorchRLModule
from ray.rllib.env.multi_agent_env import MultiAgentEnv
from ray.tune.registry import register_env

import maasa_env
import maasa_env.network as network

INTENT_LABELS = "intent_labels"
INTENT_LOGITS = "intent_logits"


class MaasaMultiAgentEnv(MultiAgentEnv):
    """maasa_env's ParallelEnv as an RLlib MultiAgentEnv, agents named after
    their model; each step's infos carry that step's intent labels."""

    def __init__(self, config: dict | None = None):
        super().__init__()
        config = dict(config or {})
        self.env = maasa_env.parallel_env(config.pop("scenario", "a"), **config)
        self.models = self.env.num_models
        self.possible_agents = [f"{a}_m{m}" for a in self.env.possible_agents for m in range(self.models)]
        self.agents = []
        space = self.env.observation_space(self.env.possible_agents[0])
        self.observation_spaces = {a: space for a in self.possible_agents}
        self.action_spaces = {a: gym.spaces.Discrete(3) for a in self.possible_agents}
        self._name: dict[str, str] = {}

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
        obs = self._rename(obs, infos)
        self.agents = [self._name[a] for a in self.env.agents]
        return obs, self._rename({a: {} for a in infos}, infos)

    def step(self, actions):
        inner = {a: actions[self._name[a]] for a in self.env.agents}
        obs, rewards, terms, truncs, infos = self.env.step(inner)
        r = lambda d: self._rename(d, infos)  # noqa: E731
        terms, truncs = r(terms), r(truncs)
        terms["__all__"] = not self.env.agents and all(terms.values())
        truncs["__all__"] = not self.env.agents and not terms["__all__"]
        self.agents = [self._name[a] for a in self.env.agents]
        labels = r({a: {"intent": i["intent"]} for a, i in infos.items()})
        return r(obs), r(rewards), terms, truncs, labels


def policy_of(agent_id: str, *args, **kwargs) -> str:
    return f"R{int(agent_id.rsplit('_m', 1)[1]) + 1}"


def orthogonal_(module) -> None:
    """CleanRL's orthogonal initialisation, as the Rust preset
    (``learning::params::orthogonal_init``): gain √2 on hidden layers, 0.01
    on the policy head, 1 on the value and intent heads, zero biases."""
    for name, lin in module.layers.items():
        gain = {"policy": 0.01, "value_head": 1.0, "intent_out": 1.0}.get(name, 2**0.5)
        torch.nn.init.orthogonal_(lin.weight, gain)
        if lin.bias is not None:
            torch.nn.init.zeros_(lin.bias)


class PaperNetworkModule(TorchRLModule, ValueFunctionAPI):
    """The paper's network (``network.torch_module``) as an RLModule: action
    logits, value and, for MAASA, the intent logits for the loss."""

    def setup(self):
        cfg = self.model_config
        self.net = network.torch_module(network.program(cfg["framework"], cfg["attention"]))
        orthogonal_(self.net)

    def _outputs(self, batch):
        obs = batch[Columns.OBS]
        return self.net.logits(obs["own"], obs["intruders"], obs["mask"] > 0.5)

    def _forward(self, batch, **kwargs):
        logits, _, _ = self._outputs(batch)
        return {Columns.ACTION_DIST_INPUTS: logits}

    def _forward_train(self, batch, **kwargs):
        logits, value, intent = self._outputs(batch)
        out = {Columns.ACTION_DIST_INPUTS: logits, Columns.EMBEDDINGS: value}
        if intent is not None:
            out[INTENT_LOGITS] = intent
        return out

    def compute_values(self, batch: dict[str, Any], embeddings: Any = None):
        return embeddings if embeddings is not None else self._outputs(batch)[1]


class IntentLabels(ConnectorV2):
    """Puts each timestep's intent labels in the train batch: the infos that
    follow an observation name the actions its intruders took (−1 where
    there is none, and at the bootstrap timestep PPO appends)."""

    def __call__(self, *, rl_module, batch, episodes, explore=None, shared_data=None, **kwargs):
        for sa_episode in self.single_agent_episode_iterator(episodes, agents_that_stepped_only=False):
            n = len(sa_episode)
            k = sa_episode.get_observations(0)["mask"].shape[0]
            infos = sa_episode.get_infos()
            labels = [
                np.asarray(infos[t + 1].get("intent", -np.ones(k)), np.int64)
                if t + 1 < len(infos) and "intent" in infos[t + 1]
                else -np.ones(k, np.int64)
                for t in range(n)
            ]
            self.add_n_batch_items(batch, INTENT_LABELS, labels, n, sa_episode)
        return batch


class IntentPPOLearner(PPOTorchLearner):
    """RLlib's PPO loss plus MAASA's intent cross-entropy (mean over the
    labelled intruder rows of the minibatch, as ``learning::ppo``)."""

    def compute_loss_for_module(self, *, module_id, config, batch, fwd_out):
        loss = super().compute_loss_for_module(module_id=module_id, config=config, batch=batch, fwd_out=fwd_out)
        if INTENT_LOGITS not in fwd_out:
            return loss
        labels = batch[INTENT_LABELS]
        if Columns.LOSS_MASK in batch:
            labels = torch.where(batch[Columns.LOSS_MASK][:, None], labels, torch.full_like(labels, -1))
        used = labels >= 0
        if not bool(used.any()):
            return loss
        picked = torch.log_softmax(fwd_out[INTENT_LOGITS][used], dim=-1).gather(1, labels[used][:, None])
        ce = -picked.mean()
        self.metrics.log_value((module_id, "intent_ce"), ce.item(), window=1)
        return loss + config.learner_config_dict["intent_coef"] * ce


FLOWN: list[int] = []  # every episode's score in this process (the local runner's), for --fly


class Score(RLlibCallback):
    """Logs the paper's score (aircraft that reached their goal) of each
    episode: an aircraft's last reward pays the LOS reward on a loss of
    separation, at most α + ψ + ν in magnitude at its goal."""

    def on_episode_end(self, *, episode, metrics_logger, prev_episode_chunks=None, **kwargs):
        last = {}
        for chunk in [*(prev_episode_chunks or []), episode]:  # an episode can span sampling rounds
            for agent, single in chunk.agent_episodes.items():
                r = single.get_rewards()
                if len(r):
                    last[agent] = r[-1]
        score = sum(1 for r in last.values() if r > -1.0)  # for an LOS reward of -1 or less
        FLOWN.append(score)
        metrics_logger.log_value("aircraft", len(last), reduce="mean", window=1)
        # The local runner's window is reduced (and emptied) at every update:
        # this is the mean of the update's episodes; rolling means over
        # more episodes are computed from these.
        metrics_logger.log_value("score", score, reduce="mean", window=150)
        metrics_logger.log_value("score_last", score, reduce="mean", window=1)


def save(algo, policies, args) -> None:
    """Each policy's weights as our checkpoint (written whole or not at all)."""
    weights = [algo.get_module(pid).net.checkpoint_weights() for pid in sorted(policies)]
    network.save_checkpoint(args.save, weights, args.framework, args.attention, args.scenario)


def fly(algo, policies, args) -> None:
    """Flies the checkpoint ``args.fly`` (ours: one written by ``--save`` or
    by ``cargo xtask train``) in RLlib's own environment runner, without
    training, and prints each episode's score: RLlib's flight of the
    weights ``cargo xtask eval`` tests."""
    _, weights = network.load_checkpoint(args.fly)
    for pid, w in zip(sorted(policies), weights):
        algo.env_runner.module[pid].net.load_checkpoint_weights(w)
    algo.env_runner.sample(num_episodes=args.episodes, random_actions=False)
    scores = FLOWN[: args.episodes]
    print(json.dumps({"checkpoint": args.fly, "episodes": len(scores), "scores": scores,
                      "mean_score": sum(scores) / len(scores)}))
    algo.stop()
    ray.shutdown()


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--scenario", default="a")
    p.add_argument("--framework", default="maasa", choices=["maasa", "d2mav-a"])
    p.add_argument("--attention", default="scaled", choices=["scaled", "authors"])
    p.add_argument("--episodes", type=int, default=8, help="training episodes (about 4 an update)")
    p.add_argument("--env-runners", type=int, default=0, help="Ray workers playing episodes (0: this process)")
    p.add_argument("--address", default=None, help="Ray cluster address (`auto` inside a cluster); default: local")
    p.add_argument("--envs", type=int, default=4, help="environments a runner steps together: episodes an update")
    p.add_argument("--los-reward", type=float, default=-5.0, help="reward of a loss of separation (preset tuned: -5)")
    p.add_argument("--threads", type=int, default=1, help="PyTorch threads (small batches: 1 is fastest)")
    p.add_argument("--seed", type=int, default=1)
    p.add_argument("--out", default=None, help="write one JSON line per update here")
    p.add_argument("--save", default=None, help="write each policy's weights as our checkpoint here at the end")
    p.add_argument("--save-every", type=int, default=10, help="... and after every this many updates")
    p.add_argument("--fly", default=None, help="fly this checkpoint for --episodes in RLlib's runner, no training")
    args = p.parse_args()
    for flag, value in (("--episodes", args.episodes), ("--envs", args.envs), ("--save-every", args.save_every),
                        ("--threads", args.threads)):
        if value < 1:
            p.error(f"{flag} must be at least 1, got {value}")
    if not np.isfinite(args.los_reward) or args.los_reward > -1.0:
        p.error(f"--los-reward must be a finite number <= -1 (the score counts a final reward below -1 as a loss), got {args.los_reward}")
    if args.fly is not None and not os.path.isfile(args.fly):
        p.error(f"--fly {args.fly}: no such checkpoint file")

    torch.set_num_threads(args.threads)
    ray.init(address=args.address, include_dashboard=False)
    register_env("maasa", lambda cfg: MaasaMultiAgentEnv(cfg))
    probe = maasa_env.parallel_env(args.scenario)
    models = probe.num_models
    policies = {f"R{m + 1}": None for m in range(models)}
    # Whole episodes of at least this many steps each environment: one each
    # (case A's last 500-800 decision steps), so 4 episodes an update.
    steps_per_update = args.envs * 500
    total_steps = args.episodes * 730  # case A's episode under Hold
    model_config = {"framework": args.framework, "attention": args.attention}
    config = (
        PPOConfig()
        .environment("maasa", env_config={"scenario": args.scenario, "los_reward": args.los_reward})
        .env_runners(
            num_env_runners=args.env_runners,
            num_envs_per_env_runner=args.envs,
            batch_mode="complete_episodes",
            rollout_fragment_length="auto",
            sample_timeout_s=3600,
        )
        .callbacks(Score)
        .multi_agent(policies=set(policies), policy_mapping_fn=policy_of)
        .rl_module(
            rl_module_spec=MultiRLModuleSpec(
                rl_module_specs={
                    pid: RLModuleSpec(module_class=PaperNetworkModule, model_config=model_config) for pid in policies
                }
            )
        )
        .training(
            lr=[[0, 1e-3], [total_steps, 1e-9]],
            gamma=0.99,
            lambda_=0.95,
            clip_param=0.4,
            entropy_coeff=1e-4,
            vf_loss_coeff=1.0,
            vf_clip_param=float("inf"),
            use_kl_loss=False,
            grad_clip=0.5,
            grad_clip_by="global_norm",
            train_batch_size_per_learner=steps_per_update,
            minibatch_size=256,
            num_epochs=2,
        )
        .learners(
            learner_class=IntentPPOLearner,
            learner_connector=lambda *a, **k: IntentLabels(),
            learner_config_dict={"intent_coef": 1.0},
        )
        .debugging(seed=args.seed)
    )
    algo = config.build_algo()
    if args.fly:
        fly(algo, policies, args)
        return
    out = open(args.out, "w") if args.out else None
    episodes, started = 0, time.perf_counter()
    while episodes < args.episodes:
        t = time.perf_counter()
        result = algo.train()
        seconds = time.perf_counter() - t
        runners = result.get("env_runners", {})
        episodes += int(runners.get("num_episodes") or 0)
        per_agent = (runners.get("num_agent_steps_sampled") or {}).values()
        agent_steps = float(sum(v for v in per_agent if v == v))  # NaN: an agent not seen this round
        line = {
            "iteration": int(result.get("training_iteration", 0)),
            "episodes": episodes,
            "seconds": round(seconds, 2),
            "wall_s": round(time.perf_counter() - started, 1),
            "score_mean": runners.get("score"),
            "score_last": runners.get("score_last"),
            "aircraft": runners.get("aircraft"),
            "agent_steps": agent_steps,
            "agent_steps_per_s": round(agent_steps / seconds, 1),
            "intent_ce": {pid: (result.get("learners", {}).get(pid) or {}).get("intent_ce") for pid in sorted(policies)},
        }
        print(json.dumps(line, default=str), flush=True)
        if out:
            out.write(json.dumps(line, default=str) + "\n")
            out.flush()
        if args.save and line["iteration"] % args.save_every == 0:
            save(algo, policies, args)
    if args.save:
        save(algo, policies, args)
        print(f"saved {args.save}: cargo xtask eval --scenario {args.scenario} --policy {args.save}")
    algo.stop()
    ray.shutdown()


if __name__ == "__main__":
    main()
