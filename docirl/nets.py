"""Network building blocks shared by SAC, the ensemble and the DDM.

``VectorizedLinear`` holds the weights of E independent linear layers as one tensor
``[E, in, out]`` so that an ensemble (twin critics, ensemble dynamics members) runs as a single
batched matmul instead of a Python loop over networks (CORL habit).
"""

from __future__ import annotations

import contextlib
import math
from typing import Sequence

import torch
from torch import nn


PRECISIONS = ("fp32", "bf16")


def check_precision(precision: str, where: str) -> None:
    """Raise a ValueError naming ``where`` unless ``precision`` is one of ``PRECISIONS``."""
    if precision not in PRECISIONS:
        raise ValueError(f"{where} must be one of {PRECISIONS}, got {precision!r}")


def precision_context(device: torch.device | str, precision: str) -> contextlib.AbstractContextManager:
    """The context for a forward pass at ``precision``: nothing for ``fp32``; for ``bf16``
    ``torch.autocast`` on ``device``'s type (cpu or cuda), which runs matmuls (mm, addmm, bmm,
    baddbmm, linear) in bfloat16 while parameters, gradients and optimiser state stay float32.
    Run only the forward pass inside it (backward follows the dtypes the forward chose)."""
    check_precision(precision, "precision")
    if precision == "fp32":
        return contextlib.nullcontext()
    return torch.autocast(device_type=torch.device(device).type, dtype=torch.bfloat16)


class VectorizedLinear(nn.Module):
    """E independent affine maps: ``x [E, B, in] -> [E, B, out]`` via ``torch.baddbmm``."""

    def __init__(self, in_features: int, out_features: int, ensemble_size: int):
        super().__init__()
        self.in_features = in_features
        self.out_features = out_features
        self.ensemble_size = ensemble_size
        self.weight = nn.Parameter(torch.empty(ensemble_size, in_features, out_features))
        self.bias = nn.Parameter(torch.empty(ensemble_size, 1, out_features))
        self.reset_parameters()

    def reset_parameters(self) -> None:
        # Same init as nn.Linear (kaiming-uniform with a=sqrt(5)), member by member.
        bound = 1.0 / math.sqrt(self.in_features)
        nn.init.uniform_(self.weight, -bound, bound)
        nn.init.uniform_(self.bias, -bound, bound)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        # x: [E, B, in] -> [E, B, out]
        if x.dim() != 3 or x.shape[0] != self.ensemble_size:
            raise ValueError(
                f"VectorizedLinear expects input [E={self.ensemble_size}, B, {self.in_features}], "
                f"got {tuple(x.shape)}"
            )
        return torch.baddbmm(self.bias, x, self.weight)


def mlp(
    in_dim: int,
    out_dim: int,
    hidden: Sequence[int],
    activation: type[nn.Module] = nn.ReLU,
) -> nn.Sequential:
    """A plain MLP ``in_dim -> hidden... -> out_dim`` with ``activation`` between layers."""
    layers: list[nn.Module] = []
    last = in_dim
    for width in hidden:
        layers += [nn.Linear(last, width), activation()]
        last = width
    layers.append(nn.Linear(last, out_dim))
    return nn.Sequential(*layers)


class VectorizedMLP(nn.Module):
    """E independent MLPs evaluated as one batched matmul per layer.

    ``forward(x)`` accepts ``[B, in]`` (broadcast to every member) or ``[E, B, in]`` and returns
    ``[E, B, out]``.
    """

    def __init__(
        self,
        in_dim: int,
        out_dim: int,
        hidden: Sequence[int],
        ensemble_size: int,
        activation: type[nn.Module] = nn.ReLU,
    ):
        super().__init__()
        self.ensemble_size = ensemble_size
        dims = [in_dim, *hidden, out_dim]
        self.layers = nn.ModuleList(
            VectorizedLinear(a, b, ensemble_size) for a, b in zip(dims[:-1], dims[1:])
        )
        self.activation = activation()

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        if x.dim() == 2:  # [B, in] -> [E, B, in]
            x = x.unsqueeze(0).expand(self.ensemble_size, -1, -1)
        for i, layer in enumerate(self.layers):
            x = layer(x)
            if i < len(self.layers) - 1:
                x = self.activation(x)
        return x  # [E, B, out]
