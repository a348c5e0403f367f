"""The networks the project builds itself (the RL policies are SB3's), and the environment factory
type every stage takes."""

from __future__ import annotations

from collections.abc import Callable

import gymnasium as gym
import torch
from torch import nn

EnvFactory = Callable[[], gym.Env]
"""Makes a fresh environment (a setting's ``Variant.make``): each stage builds its own copies."""


def mlp(
    sizes: list[int], dropout: float = 0.0, spectral_norm: bool = False, activation: type[nn.Module] = nn.Tanh
) -> nn.Sequential:
    """Linear layers of ``sizes`` with ``activation`` (tanh) between them (and dropout after
    each, if > 0)."""
    layers: list[nn.Module] = []
    for i in range(len(sizes) - 1):
        linear = nn.Linear(sizes[i], sizes[i + 1])
        layers.append(nn.utils.parametrizations.spectral_norm(linear) if spectral_norm else linear)
        if i < len(sizes) - 2:
            layers.append(activation())
            if dropout > 0:
                layers.append(nn.Dropout(dropout))
    return nn.Sequential(*layers)


class Residual(nn.Module):
    """6 linear layers of ``width``, ReLU: in -> width, two blocks x + W2 relu(W1 x), -> out (the
    RA-L paper's "6-layer residual network", read as 6 linear layers)."""

    def __init__(self, inputs: int, outputs: int, width: int) -> None:
        super().__init__()
        self.first = nn.Linear(inputs, width)
        self.blocks = nn.ModuleList(
            nn.Sequential(nn.Linear(width, width), nn.ReLU(), nn.Linear(width, width)) for _ in range(2)
        )
        self.last = nn.Linear(width, outputs)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        h = torch.relu(self.first(x))
        for block in self.blocks:
            h = torch.relu(h + block(h))
        return self.last(h)


class ResidualStack(nn.Module):
    """The inverse model of Cao & Sadigh's code (RA-L 2021): in -> width, then ``depth`` layers
    each h <- relu(h + relu(W h)), then -> out: depth + 2 linear layers (their code: depth 6)."""

    def __init__(self, inputs: int, outputs: int, width: int, depth: int = 6) -> None:
        super().__init__()
        self.first = nn.Linear(inputs, width)
        self.hidden = nn.ModuleList(nn.Linear(width, width) for _ in range(depth))
        self.last = nn.Linear(width, outputs)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        h = torch.relu(self.first(x))
        for layer in self.hidden:
            h = torch.relu(h + torch.relu(layer(h)))
        return self.last(h)
