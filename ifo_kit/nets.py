"""Networks shared by the video methods: one Nature-DQN CNN builder, one batched inference.

The discriminator D (``discriminator.py``), TCN's frame embedding (``methods/tcn.py``) and
BCO's inverse dynamics model and cloned policy (``methods/bco.py``) all read 64x64 frames
with the same encoder (Mnih et al. 2015, "Nature DQN"), built here by :func:`nature_cnn`:

    (B, C, 64, 64) -> conv 8x8/4 -> (B, c1, 15, 15) -> conv 4x4/2 -> (B, c2, 6, 6)
                   -> conv 3x3/1 -> (B, c3, 4, 4) -> flatten (B, 16 c3)
                   -> linear -> (B, hidden) -> linear -> (B, out_features)

with an activation after every layer but the last. :func:`batched_inference` runs any of
them over a large array in chunks without building a graph.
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
        activation: zero-argument factory of the activation placed after every layer but
            the last (e.g. ``nn.ReLU`` or ``lambda: nn.LeakyReLU(0.2)``).
        wrap: applied to every conv and linear layer right after it is created (e.g.
            ``nn.utils.parametrizations.spectral_norm``).
        image_size: side of the square input frames.

    Returns:
        ``nn.Sequential`` mapping (B, in_channels, image_size, image_size) float to
        (B, out_features). Layers (and so parameters, and the draws from torch's global
        RNG that initialise them) are created in order: conv1, conv2, conv3, linear,
        linear; module indices 0, 2, 4 are the convs, 7 and 9 the linear layers.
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
    """``function`` over ``inputs`` in chunks of ``batch_size`` rows, without gradients.

    Args:
        function: maps an (n, ...) array or tensor to an (n, ...) tensor (a module, or a
            bound method such as ``model.forward``).
        inputs: (N, ...) numpy array or tensor; chunks are passed as they are (numpy stays
            numpy), so the function's own input conversion applies.
        batch_size: rows per call; bounds the memory of one forward pass.

    Returns:
        the outputs concatenated along dim 0, shape (N, ...).
    """
    if len(inputs) == 0:
        raise ValueError("batched_inference needs at least one input row")
    return torch.cat([function(inputs[start:start + batch_size])
                      for start in range(0, len(inputs), batch_size)])


def to_unit_float(images) -> torch.Tensor:
    """Network input: uint8 array or tensor -> float tensor in [0, 1]; float input is
    taken as already scaled and only cast."""
    if isinstance(images, np.ndarray):
        images = torch.from_numpy(images)
    return images.float().div_(255.0) if images.dtype == torch.uint8 else images.float()
