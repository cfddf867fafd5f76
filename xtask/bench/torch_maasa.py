"""The MAASA network and one PPO training step in PyTorch, for `cargo xtask bench`.

The same network as learning/src/net.rs, written the way a PyTorch
user would (the paper's): intruders padded to K slots with a mask, the
key/value projections applied to every slot. Prints one JSON object of
median timings. Run by `cargo xtask bench` when `import torch` works;
usable alone: python3 torch_maasa.py --threads 2

Where the Python binding is installed beside torch, the module is first
checked against the network the Rust crate describes
(`maasa_env.network.torch_module`, recorded from the Rust forward pass):
the same weights, the same outputs within 1e-5 on a random batch with
padding and an ownship with no intruder ("checked" in the JSON).
"""

import argparse
import json
import math
import statistics
import time

import torch
from torch import nn
import torch.nn.functional as F

OWN, INTR, H, TRUNK, A = 8, 10, 128, 256, 3
SLOPE = 0.2


class Maasa(nn.Module):
    def __init__(self):
        super().__init__()
        self.own1, self.own2 = nn.Linear(OWN, H), nn.Linear(H, H)
        self.int1, self.int2 = nn.Linear(INTR, H), nn.Linear(H, H)
        self.intent = nn.ModuleList([nn.Linear(H, H) for _ in range(3)])
        self.intent_out = nn.Linear(H, A)
        self.merge = nn.Linear(H + A, H)
        self.query, self.key, self.value = nn.Linear(H, H), nn.Linear(H, H), nn.Linear(H, H)
        self.fc1, self.fc2 = nn.Linear(2 * H, TRUNK), nn.Linear(TRUNK, TRUNK)
        self.policy, self.value_head = nn.Linear(TRUNK, A), nn.Linear(TRUNK, 1)

    def forward(self, own, intruders, mask):
        act = lambda x: F.leaky_relu(x, SLOPE)
        b, k, _ = intruders.shape
        o = act(self.own2(act(self.own1(own))))
        h = act(self.int2(act(self.int1(intruders))))
        z = h
        for layer in self.intent:
            z = act(layer(z))
        intent = self.intent_out(z)
        h = act(self.merge(torch.cat([h, intent.softmax(-1)], -1)))
        q = self.query(o).unsqueeze(1)
        keys, values = self.key(h), self.value(h)
        scores = (q * keys).sum(-1) / math.sqrt(H)
        scores = scores.masked_fill(mask == 0, -1e9)
        w = scores.softmax(-1) * mask
        pooled = (w.unsqueeze(-1) * values).sum(1)
        t = act(self.fc2(act(self.fc1(torch.cat([o, pooled], -1)))))
        return self.policy(t), self.value_head(t).squeeze(-1), intent


def check_against_the_rust_description(net, k):
    """The largest difference between this module's outputs and those of
    the module built from the Rust crate's program, on this module's
    weights; None when maasa_env is not installed."""
    try:
        import maasa_env.network as network
    except ImportError:
        return None
    reference = network.torch_module(network.program("maasa", "scaled"))
    layers = reference.layers
    with torch.no_grad():
        pairs = [("own1", net.own1), ("own2", net.own2), ("int1", net.int1), ("int2", net.int2),
                 ("intent_out", net.intent_out), ("query", net.query), ("key", net.key),
                 ("value", net.value), ("fc2", net.fc2), ("policy", net.policy), ("value_head", net.value_head)]
        pairs += [(f"intent{i + 1}", layer) for i, layer in enumerate(net.intent)]
        for name, layer in pairs:
            layers[name].weight.copy_(layer.weight)
            layers[name].bias.copy_(layer.bias)
        # A layer on a concatenation is the program's two layers side by side.
        for whole, first, second, width in (("merge", "merge_h", "merge_p", H), ("fc1", "fc1_own", "fc1_ctx", H)):
            w = getattr(net, whole)
            layers[first].weight.copy_(w.weight[:, :width])
            layers[first].bias.copy_(w.bias)
            layers[second].weight.copy_(w.weight[:, width:])
        b = 16
        own, intr = torch.rand(b, OWN) * 2 - 1, torch.rand(b, k, INTR) * 2 - 1
        mask = torch.rand(b, k) < 0.6
        mask[0] = False
        logits, value, intent = net(own, intr, mask.float())
        probs, ref_value, ref_intent = reference(own.numpy(), intr.numpy(), mask.numpy())
        m = mask.unsqueeze(-1)
        return max(
            (logits.softmax(-1) - probs).abs().max().item(),
            (value - ref_value).abs().max().item(),
            ((intent.softmax(-1) - ref_intent) * m).abs().max().item(),
        )


def median_time(f, warmup, reps):
    for _ in range(warmup):
        f()
    times = []
    for _ in range(reps):
        t = time.perf_counter()
        f()
        times.append(time.perf_counter() - t)
    return statistics.median(times)


def measure(net, k, args, precision):
    # bf16: PyTorch's fastest CPU setting, the forward's products in bf16
    # (oneDNN, AMX where present); the backward follows the forward's dtypes.
    ctx = lambda: torch.autocast("cpu", dtype=torch.bfloat16, enabled=precision == "bf16")
    run = {"inference_s": {}}
    with torch.inference_mode(), ctx():
        for b in (1, 32, 256):
            own, intr, mask = torch.rand(b, OWN) * 2 - 1, torch.rand(b, k, INTR) * 2 - 1, torch.ones(b, k)

            def infer():
                logits, value, intent = net(own, intr, mask)
                return logits.softmax(-1), value, intent.softmax(-1)

            run["inference_s"][str(b)] = median_time(infer, 10, max(args.reps, 200 // b))

    n = args.samples
    own, intr, mask = torch.rand(n, OWN) * 2 - 1, torch.rand(n, k, INTR) * 2 - 1, torch.ones(n, k)
    actions, labels = torch.randint(0, A, (n,)), torch.randint(0, A, (n, k))
    old_logp, adv, ret = torch.full((n,), -math.log(3)), torch.rand(n) * 2 - 1, torch.rand(n) * 2 - 1
    opt = torch.optim.Adam(net.parameters(), lr=1e-4)

    def ppo_step():
        with ctx():
            logits, value, intent = net(own, intr, mask)
        logp_all = logits.float().log_softmax(-1)
        logp = logp_all.gather(1, actions.unsqueeze(1)).squeeze(1)
        ratio = (logp - old_logp).exp()
        a = (adv - adv.mean()) / (adv.std() + 1e-8)
        pg = -torch.min(ratio * a, ratio.clamp(0.6, 1.4) * a).mean()
        v = ((value.float() - ret) ** 2).mean()
        ent = -(logp_all.exp() * logp_all).sum(-1).mean()
        ce = F.cross_entropy(intent.float().reshape(-1, A), labels.reshape(-1), reduction="none")
        ce = (ce * mask.reshape(-1)).sum() / mask.sum()
        loss = pg + v - 1e-4 * ent + ce
        opt.zero_grad(set_to_none=False)
        loss.backward()
        nn.utils.clip_grad_norm_(net.parameters(), 0.5)
        opt.step()

    run["ppo_step_s"] = median_time(ppo_step, 3, args.reps)
    return run


def main():
    p = argparse.ArgumentParser()
    p.add_argument("--threads", type=int, default=2)
    p.add_argument("--slots", type=int, default=10)
    p.add_argument("--samples", type=int, default=2048)
    p.add_argument("--reps", type=int, default=20)
    p.add_argument("--precisions", default="f32", help="comma-separated: f32, bf16 (torch.autocast)")
    args = p.parse_args()
    torch.set_num_threads(args.threads)
    torch.manual_seed(0)
    k = args.slots
    net = Maasa()
    diff = check_against_the_rust_description(net, k)
    if diff is not None and diff > 1e-5:
        raise SystemExit(f"the benchmark's module differs from the Rust network's description by {diff}")
    out = {"torch": torch.__version__, "threads": torch.get_num_threads(), "checked": diff is not None, "runs": {}}
    for precision in args.precisions.split(","):
        out["runs"][precision] = measure(net, k, args, precision)
    out["ppo_samples"] = args.samples
    out["slots"] = k
    print(json.dumps(out))


if __name__ == "__main__":
    main()
