"""The paper's network outside Rust: NumPy and PyTorch, from one description.

The description is the network's *program* (``program()``): its layers and
its forward pass as a list of steps over named layers, recorded by the Rust
crate from its own forward pass (``learning::program``; the step table is in
its docs). ``Network`` runs a program on NumPy (float64: a reference for the
Rust float32 pass) and ``torch_module`` builds a ``torch.nn.Module`` that runs
the same steps, its parameters named as in our checkpoints. Both read the
weights of a safetensors checkpoint written by ``cargo xtask train``
(``load_checkpoint``), and ``save_checkpoint`` writes weights trained here
as one that ``cargo xtask eval`` flies; ``tests/test_network.py`` checks NumPy against the
Rust network on random batches (and PyTorch, where torch is installed).

Inputs are laid out as ``VecEnv`` lays them out: ``own`` ``(B, 8)``,
``intruders`` ``(B, K, 10)`` and ``mask`` ``(B, K)``; the rows ``mask``
marks are each ownship's intruders, in order.

>>> import maasa_env.network as net
>>> p = net.program("maasa")
>>> [s["op"] for s in p["steps"]][:3]
['input', 'input', 'stack']
"""

from __future__ import annotations

import json
import math
from typing import Any

import numpy as np

from . import _core


def program(framework: str = "maasa", attention: str = "scaled") -> dict[str, Any]:
    """The network of ``framework`` (``maasa`` or ``d2mav-a``) with
    ``attention`` (``scaled`` or ``authors``), as the Rust crate records it."""
    return json.loads(_core.network_program(framework, attention))


def load_checkpoint(path: str) -> tuple[dict[str, Any], list[dict[str, np.ndarray]]]:
    """A checkpoint's metadata and each model's weights (``NAME.weight``,
    ``NAME.bias``; Adam's moments left out)."""
    from safetensors import safe_open

    with safe_open(path, framework="np") as f:
        meta = json.loads(f.metadata()["maasa"])
        models: dict[int, dict[str, np.ndarray]] = {}
        for key in f.keys():
            head, _, name = key.partition(".")
            if not head.startswith("model") or name.startswith("adam_"):
                continue
            models.setdefault(int(head[len("model"):]), {})[name] = f.get_tensor(key)
    return meta, [models[m] for m in sorted(models)]


def save_checkpoint(
    path: str,
    weights: list[dict[str, np.ndarray]],
    framework: str = "maasa",
    attention: str = "scaled",
    scenario: str = "elsewhere",
) -> None:
    """Writes ``weights`` (one dict a model, as ``load_checkpoint`` gives
    them or ``checkpoint_weights()`` of ``torch_module``) as our checkpoint:
    ``cargo xtask eval --policy PATH`` and ``Policy.load(PATH)`` fly it.
    The file is written whole or not at all (a temporary file renamed)."""
    import os
    import tempfile

    as_f32 = [{k: np.ascontiguousarray(v, dtype=np.float32) for k, v in w.items()} for w in weights]
    data = _core.encode_checkpoint(as_f32, framework, attention, scenario)
    folder = os.path.dirname(os.path.abspath(path))
    fd, tmp = tempfile.mkstemp(dir=folder, prefix=".", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        os.unlink(tmp)
        raise


def program_of(meta: dict[str, Any]) -> dict[str, Any]:
    """The program of a checkpoint's network (its metadata names the
    framework, and the attention where it is not the default)."""
    return program(meta["framework"], meta.get("attention", "scaled"))


class _NumPy:
    """The array operations the interpreter uses, on NumPy."""

    @staticmethod
    def asarray(x):
        return np.asarray(x, dtype=np.float64)

    @staticmethod
    def mask(m, like):
        return np.asarray(m, dtype=bool)

    @staticmethod
    def softmax(x):
        e = np.exp(x - x.max(axis=-1, keepdims=True))
        return e / e.sum(axis=-1, keepdims=True)

    @staticmethod
    def masked_softmax(x, m):
        top = np.where(m, x, -np.inf).max(axis=-1, keepdims=True, initial=-np.inf)
        e = np.where(m, np.exp(np.where(m, x - np.where(np.isfinite(top), top, 0.0), 0.0)), 0.0)
        total = e.sum(axis=-1, keepdims=True)
        return e / np.where(total > 0, total, 1.0)

    @staticmethod
    def tanh(x):
        return np.tanh(x)

    @staticmethod
    def finite(x):
        return bool(np.isfinite(x).all())

    @staticmethod
    def leaky(x, slope):
        return np.where(x >= 0, x, slope * x)

    @staticmethod
    def expand(x, keep, k):
        out = np.zeros((x.shape[0], k, *x.shape[2:]), dtype=x.dtype)
        out[:, keep] = x
        return out


class _Torch:
    """The same operations on PyTorch tensors."""

    def __init__(self, torch):
        self.torch = torch

    def asarray(self, x):
        return self.torch.as_tensor(x, dtype=self.torch.float32)

    def mask(self, m, like):
        return self.torch.as_tensor(m, dtype=self.torch.bool, device=like.device)

    def softmax(self, x):
        return self.torch.softmax(x, dim=-1)

    def masked_softmax(self, x, m):
        t = self.torch
        zero = t.zeros_like(x)
        if x.shape[-1] == 0:
            return zero
        top = t.where(m, x, t.full_like(x, -float("inf"))).amax(dim=-1, keepdim=True).detach()
        top = t.where(t.isfinite(top), top, t.zeros_like(top))
        e = t.where(m, t.exp(t.where(m, x - top, zero)), zero)
        total = e.sum(dim=-1, keepdim=True)
        return e / t.where(total > 0, total, t.ones_like(total))

    def tanh(self, x):
        return self.torch.tanh(x)

    def finite(self, x):
        return bool(self.torch.isfinite(x).all())

    def leaky(self, x, slope):
        return self.torch.nn.functional.leaky_relu(x, slope)

    def expand(self, x, keep, k):
        out = self.torch.zeros((x.shape[0], k, *x.shape[2:]), dtype=x.dtype, device=x.device)
        out[:, keep] = x
        return out


def _run(prog, weight, bias, xp, own, intruders, mask):
    """Runs ``prog`` with layer parameters ``weight(name)`` and ``bias(name)``
    (``None`` without one) on backend ``xp``. Returns the action logits
    ``(B, 3)``, the values ``(B,)`` and, for MAASA, the intent logits
    ``(B, K, 3)`` (meaningless at padding: ``_distributions`` zeroes them).

    Intruder rows are carried padded, ``(B, K, H)``: every layer acts on one
    row at a time, so a padding row changes no real row, and the attention
    and the intent head read ``mask`` alone (a padding row weighs 0; an
    agent with no intruder pools to 0, as in Rust). Slots no agent of the
    batch fills are left out, and put back as zeros in the intent."""
    own = xp.asarray(own)
    rows = xp.asarray(intruders)
    if not (xp.finite(own) and xp.finite(rows)):
        raise ValueError("own and intruders must be finite")  # as Policy.act refuses them
    mask = xp.mask(mask, own)
    k = mask.shape[1]
    keep = mask.any(0)
    rows, mask = rows[:, keep], mask[:, keep]
    slope = prog["leaky_slope"]

    def layer(x, name):
        y = x @ weight(name).T
        bb = bias(name)
        return y if bb is None else y + bb

    def act(x, activation):
        return x if activation == "identity" else xp.leaky(x, slope)

    def through(x, layers):
        for a in layers:
            x = act(layer(x, a["layer"]), a["activation"])
        return x

    def attention(q_in, h):
        authors = prog["attention"] == "authors"
        q = q_in if authors else layer(q_in, "query")
        keys = h @ weight("key").T if authors else layer(h, "key")
        scale = 1.0 if authors else 1.0 / math.sqrt(h.shape[-1])
        w = xp.masked_softmax((keys * q[:, None, :]).sum(-1) * scale, mask)  # (B, K)
        mean_h = (w[:, :, None] * h).sum(1)
        pooled = mean_h @ weight("value").T if authors else layer(mean_h, "value")
        none = (w.sum(-1) == 0)[:, None]  # no intruder: pools to 0, bias and all
        pooled = pooled * (1 - none * 1.0)
        return xp.tanh(pooled) if authors else pooled

    values = []
    for s in prog["steps"]:
        op = s["op"]
        if op == "input":
            values.append(through(own if s["input"] == "own" else rows, s["layers"]))
        elif op == "stack":
            values.append(through(values[s["x"]], s["layers"]))
        elif op == "pair":
            (la, a), (lb, bx) = s["a"], s["b"]
            values.append(act(layer(values[a], la) + values[bx] @ weight(lb).T, s["activation"]))
        elif op == "softmax":
            values.append(xp.softmax(values[s["x"]]))
        elif op == "attention":
            values.append(attention(values[s["own"]], values[s["h"]]))
        else:
            raise ValueError(f"unknown step `{op}` in the program")
    out = prog["outputs"]
    logits = values[out["logits"]]
    value = values[out["value"]][:, 0]
    intent = None
    if out["intent"] is not None:
        intent = xp.expand(values[out["intent"]], keep, k)
    return logits, value, intent


def _distributions(xp, logits, value, intent, mask):
    """``_run``'s logits as ``(probs, value, intent)``: the intent a
    distribution per intruder row, zero at padding."""
    if intent is not None:
        intent = xp.softmax(intent) * xp.mask(mask, intent)[..., None]
    return xp.softmax(logits), value, intent


def _check_weights(prog, weights):
    for spec in prog["layers"]:
        name = spec["name"]
        want = {f"{name}.weight": (spec["outputs"], spec["inputs"])}
        if spec["bias"]:
            want[f"{name}.bias"] = (spec["outputs"],)
        for key, shape in want.items():
            if key not in weights:
                raise ValueError(f"the weights have no `{key}`")
            if tuple(weights[key].shape) != shape:
                raise ValueError(f"`{key}` has shape {tuple(weights[key].shape)}: expected {shape}")


class Network:
    """A program run on NumPy in float64 with one model's weights."""

    def __init__(self, prog: dict[str, Any], weights: dict[str, np.ndarray]):
        _check_weights(prog, weights)
        self.program = prog
        self.weights = {k: np.asarray(v, dtype=np.float64) for k, v in weights.items()}

    @classmethod
    def from_checkpoint(cls, path: str, model: int = 0) -> "Network":
        """Model ``model`` of the checkpoint (or run folder's weights file) ``path``."""
        meta, models = load_checkpoint(path)
        if not 0 <= model < len(models):
            raise ValueError(f"{path}: model {model}: it holds models 0 to {len(models) - 1}")
        return cls(program_of(meta), models[model])

    def __call__(self, own, intruders, mask):
        """``(probs, value, intent)`` of ``B`` agents (module docs)."""
        outputs = _run(
            self.program,
            lambda n: self.weights[f"{n}.weight"],
            lambda n: self.weights.get(f"{n}.bias"),
            _NumPy,
            own,
            intruders,
            mask,
        )
        return _distributions(_NumPy, *outputs, mask)


def torch_module(prog: dict[str, Any], weights: dict[str, np.ndarray] | None = None):
    """A ``torch.nn.Module`` running ``prog``: one ``nn.Linear`` per layer,
    its ``state_dict`` keyed ``layers.NAME.weight`` / ``layers.NAME.bias``
    and ``checkpoint_weights()`` keyed as our checkpoints are; ``weights``
    (as ``load_checkpoint`` gives them) are copied in when given."""
    import torch
    from torch import nn

    class ProgramNetwork(nn.Module):
        def __init__(self):
            super().__init__()
            self.program = prog
            self.layers = nn.ModuleDict(
                {s["name"]: nn.Linear(s["inputs"], s["outputs"], bias=s["bias"]) for s in prog["layers"]}
            )

        def forward(self, own, intruders, mask):
            """``(probs, value, intent)``, as ``Network``."""
            return _distributions(_Torch(torch), *self.logits(own, intruders, mask), mask)

        def logits(self, own, intruders, mask):
            """``(logits, value, intent logits)``: the logits, for a loss
            (the intent's meaningless where ``mask`` is false)."""
            return _run(
                self.program,
                lambda n: self.layers[n].weight,
                lambda n: self.layers[n].bias,
                _Torch(torch),
                own,
                intruders,
                mask,
            )

        def load_checkpoint_weights(self, w: dict[str, np.ndarray]) -> None:
            _check_weights(self.program, w)
            with torch.no_grad():
                for name, lin in self.layers.items():
                    lin.weight.copy_(torch.as_tensor(w[f"{name}.weight"]))
                    if lin.bias is not None:
                        lin.bias.copy_(torch.as_tensor(w[f"{name}.bias"]))

        def checkpoint_weights(self) -> dict[str, np.ndarray]:
            out = {}
            for name, lin in self.layers.items():
                out[f"{name}.weight"] = lin.weight.detach().numpy().copy()
                if lin.bias is not None:
                    out[f"{name}.bias"] = lin.bias.detach().numpy().copy()
            return out

    m = ProgramNetwork()
    if weights is not None:
        m.load_checkpoint_weights(weights)
    return m
