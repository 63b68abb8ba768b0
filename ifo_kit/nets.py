"""Networks shared by the video methods: the Nature-DQN CNN (Mnih et al. 2015) that D,
TCN's embedding and BCO's networks use, and one batched inference::

    (B, C, 64, 64) -> conv 8x8/4 -> (B, c1, 15, 15) -> conv 4x4/2 -> (B, c2, 6, 6)
                   -> conv 3x3/1 -> (B, c3, 4, 4) -> flatten -> linear (B, hidden)
                   -> linear (B, out_features)       (an activation after all but the last)
"""

from __future__ import annotations

from typing import Callable

import numpy as np
import torch
import torch.nn as nn

#: the Nature-DQN conv layers: (kernel, stride) of each
NATURE_CONV_LAYERS = ((8, 4), (4, 2), (3, 1))


def conv_output_size(image_size: int) -> int:
    """Side of the last conv feature map for a square ``image_size`` input (64 -> 4)."""
    for kernel, stride in NATURE_CONV_LAYERS:
        image_size = (image_size - kernel) // stride + 1
    return image_size


def _identity(module: nn.Module) -> nn.Module:
    return module


def nature_cnn(in_channels: int, out_features: int,
               channels: tuple[int, int, int] = (16, 32, 32), hidden: int = 256,
               activation: Callable[[], nn.Module] = nn.ReLU,
               wrap: Callable[[nn.Module], nn.Module] = _identity,
               image_size: int = 64) -> nn.Sequential:
    """The Nature-DQN encoder plus a linear head, as one ``nn.Sequential``.

    Args:
        in_channels: frames per input (4 for a stack, 1 for a single frame).
        out_features: width of the last (linear, un-activated) layer.
        channels: output channels of the three conv layers.
        hidden: width of the fully connected layer.
        activation: zero-argument factory of the activation after every layer but the last.
        wrap: applied to every conv and linear layer when created (e.g. spectral norm).

    Returns:
        ``nn.Sequential`` mapping (B, in_channels, image_size, image_size) float to
        (B, out_features); layers (and their draws from torch's RNG) are created in order.
    """
    layers: list[nn.Module] = []
    previous = in_channels
    for out, (kernel, stride) in zip(channels, NATURE_CONV_LAYERS):
        layers += [wrap(nn.Conv2d(previous, out, kernel, stride=stride)), activation()]
        previous = out
    flat = previous * conv_output_size(image_size) ** 2
    layers += [nn.Flatten(), wrap(nn.Linear(flat, hidden)), activation(),
               wrap(nn.Linear(hidden, out_features))]
    return nn.Sequential(*layers)


@torch.no_grad()
def batched_inference(function: Callable, inputs, batch_size: int = 1024) -> torch.Tensor:
    """``function`` over (N, ...) ``inputs`` (array or tensor, passed as they are) in
    chunks of ``batch_size`` rows, without gradients; the outputs concatenated, (N, ...)."""
    if len(inputs) == 0:
        raise ValueError("batched_inference needs at least one input row")
    return torch.cat([function(inputs[start:start + batch_size])
                      for start in range(0, len(inputs), batch_size)])


def to_unit_float(images) -> torch.Tensor:
    """uint8 array or tensor -> float tensor in [0, 1] (float input is only cast)."""
    if isinstance(images, np.ndarray):
        images = torch.from_numpy(images)
    return images.float().div_(255.0) if images.dtype == torch.uint8 else images.float()
