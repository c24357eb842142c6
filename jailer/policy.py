"""The paper's network: 3 hidden layers of 128 units, tanh on the first two (Sec. II-C).

rsl-rl's ``MLPModel`` takes one activation for every hidden layer; this subclass takes one per
layer. The paper names no activation for the third layer; we use ELU, rsl-rl's default.
"""

from __future__ import annotations

from tensordict import TensorDict

from rsl_rl.models import MLPModel
from rsl_rl.utils import resolve_nn_activation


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
