"""The paper's network: 3 hidden layers of 128 units, tanh on the first two (Sec. II-C).

rsl-rl's ``MLPModel`` takes one activation for every hidden layer; this subclass takes one per
layer. The paper names no activation for the third layer; we use ELU, rsl-rl's default.
"""

from __future__ import annotations

import torch
from rsl_rl.models import MLPModel
from rsl_rl.utils import resolve_nn_activation
from tensordict import TensorDict


class LayerwiseMLPModel(MLPModel):
    """``MLPModel`` whose hidden layers each have their own activation."""

    def __init__(
        self,
        obs: TensorDict,
        obs_groups: dict[str, list[str]],
        obs_set: str,
        output_dim: int,
        hidden_dims: tuple[int, ...] | list[int] = (128, 128, 128),
        activations: tuple[str, ...] | list[str] = ("tanh", "tanh", "elu"),
        obs_normalization: bool = True,
        distribution_cfg: dict | None = None,
    ) -> None:
        if len(activations) != len(hidden_dims):
            raise ValueError(f"{len(hidden_dims)} hidden layers need as many activations, got {list(activations)}")
        super().__init__(
            obs, obs_groups, obs_set, output_dim, hidden_dims, activations[0], obs_normalization, distribution_cfg
        )
        # rsl-rl's MLP is [Linear, act, Linear, act, …, Linear]: hidden layer i's activation sits at 2i + 1.
        for i, activation in enumerate(activations):
            self.mlp[2 * i + 1] = resolve_nn_activation(activation)


def widen_inputs(state_dict: dict, extra_inputs: int, extra_std: float) -> dict:
    """Transfer learning (paper, Sec. III-C): the state dict of a trained actor or critic, widened
    by ``extra_inputs`` observation entries appended at the end (the obstacle vectors d_i, or the
    three-point pose errors δp_k).

    The first layer's new weight columns are zero, so the widened network computes exactly what the
    original did whatever the new inputs are; its observation normaliser sees the new entries with
    mean 0 and standard deviation ``extra_std`` (their scale, so that training can move the new
    weights at the same rate as the others). The normaliser's sample count is kept: the old
    entries' statistics stay as trained.
    """
    widened = dict(state_dict)
    weight = state_dict["mlp.0.weight"]
    widened["mlp.0.weight"] = torch.cat([weight, weight.new_zeros(weight.shape[0], extra_inputs)], dim=1)
    if "obs_normalizer._mean" in state_dict:
        mean = state_dict["obs_normalizer._mean"]
        widened["obs_normalizer._mean"] = torch.cat([mean, mean.new_zeros(1, extra_inputs)], dim=1)
        widened["obs_normalizer._var"] = torch.cat(
            [state_dict["obs_normalizer._var"], mean.new_full((1, extra_inputs), extra_std**2)], dim=1)
        widened["obs_normalizer._std"] = torch.cat(
            [state_dict["obs_normalizer._std"], mean.new_full((1, extra_inputs), extra_std)], dim=1)
    return widened


def hidden_widths(state_dict: dict) -> tuple[int, ...]:
    """The hidden layer widths of an actor's or critic's state dict (rsl-rl's ``mlp.{2i}`` Linears)."""
    layers = sorted(int(key.split(".")[1]) for key in state_dict if key.startswith("mlp.") and key.endswith(".weight"))
    return tuple(state_dict[f"mlp.{i}.weight"].shape[0] for i in layers[:-1])


def widen_hidden(state_dict: dict, hidden_dims: tuple[int, ...], generator: torch.Generator) -> dict:
    """The state dict of a trained actor or critic with its hidden layers widened to ``hidden_dims``
    (each at least the trained width), computing exactly what the trained network did.

    A new unit's incoming weights and bias are drawn as torch's ``nn.Linear`` draws them
    (U(±1/√fan_in), from ``generator``), so it is active and its outgoing weights get a gradient;
    its outgoing weights are zero, and so are the old units' weights on it, so no old unit's input
    and not the output change (function-preserving widening, Chen et al. 2016, "Net2Net", with
    zero instead of copied outgoing weights). The student of the distillation (:mod:`bench.distill`)
    uses it to start as the reaching policy with more capacity to imitate the avoidance controller.
    """
    old = hidden_widths(state_dict)
    if len(old) != len(hidden_dims) or any(new < have for new, have in zip(hidden_dims, old)):
        raise ValueError(f"hidden layers {list(old)} do not widen to {list(hidden_dims)}")
    widened = dict(state_dict)
    for i in range(len(old) + 1):
        weight, bias = state_dict[f"mlp.{2 * i}.weight"], state_dict[f"mlp.{2 * i}.bias"]
        rows = hidden_dims[i] if i < len(old) else weight.shape[0]
        cols = weight.shape[1] if i == 0 else hidden_dims[i - 1]
        bound = 1.0 / cols**0.5
        new_weight = weight.new_zeros(rows, cols)
        new_weight[: weight.shape[0], : weight.shape[1]] = weight
        new_bias = weight.new_zeros(rows)
        new_bias[: weight.shape[0]] = bias
        if rows > weight.shape[0]:
            draw = torch.rand(rows - weight.shape[0], cols, generator=generator, dtype=weight.dtype)
            new_weight[weight.shape[0]:] = (2 * draw - 1) * bound
            draw = torch.rand(rows - weight.shape[0], generator=generator, dtype=weight.dtype)
            new_bias[weight.shape[0]:] = (2 * draw - 1) * bound
        widened[f"mlp.{2 * i}.weight"], widened[f"mlp.{2 * i}.bias"] = new_weight, new_bias
    return widened


def widen_optimizer_state(optimizer_state: dict, parameters: list[torch.Tensor]) -> dict:
    """The Adam state of a trained policy (``optimizer.state_dict()``) for the widened networks of
    :func:`widen_inputs`: each moment whose parameter gained input columns gets zero moments there,
    the others are kept, and so are the step counts and the learning rate the run ended at.

    Restarting Adam instead makes its first step lr·sign(g) on every weight: from the transferred
    reaching policy, at the suite's learning rate of 1e-3, that one step moved the action mean by a
    KL of 3.9 (median over the batch; measured in issue 14).
    """
    state = {}
    for index, moments in optimizer_state["state"].items():
        shape = parameters[index].shape
        widened = {}
        for name, value in moments.items():
            if value.dim() == 2 and value.shape != shape:
                if value.shape[0] != shape[0] or value.shape[1] > shape[1]:
                    raise ValueError(f"optimiser state {index}.{name} of shape {tuple(value.shape)} does not widen "
                                     f"to its parameter's {tuple(shape)}")
                value = torch.cat([value, value.new_zeros(shape[0], shape[1] - value.shape[1])], dim=1)
            widened[name] = value
        state[index] = widened
    return {"state": state, "param_groups": optimizer_state["param_groups"]}


def train_only_new_inputs(actor: torch.nn.Module, old_inputs: int) -> None:
    """Freeze a widened actor (:func:`widen_inputs`) except its first-layer weights on the inputs
    after the first ``old_inputs``: the transferred weights, biases and action std keep their
    values, and training moves only what the new inputs add. With inputs that are zero where they do
    not matter (the obstacle proximity vectors), the policy stays the transferred one there."""
    first = actor.mlp[0].weight
    for parameter in actor.parameters():
        if parameter is not first:
            parameter.requires_grad_(False)
    mask = torch.zeros_like(first)
    mask[:, old_inputs:] = 1.0
    first.register_hook(lambda grad: grad * mask)


class PolicyEnsemble(torch.nn.Module):
    """The mean action of several exported students (TorchScript policies, observation to q̇_d):
    students of one teacher with other label settings err in different places near obstacles, and
    their mean errs less than each (suites/jaco_obstacles.yaml, ``training.distill.members``)."""

    def __init__(self, members: list[torch.nn.Module]) -> None:
        super().__init__()
        if not members:
            raise ValueError("an ensemble needs at least one member")
        self.members = torch.nn.ModuleList(members)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        actions = [member(x) for member in self.members]
        return torch.stack(actions).mean(dim=0)
