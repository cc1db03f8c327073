"""The image-and-vector feature trunk shared by actor and critic (thesis Fig 5.4 and Fig 6.8).

Both vision policies of the thesis read a one-channel image (Chapter 5's grey
semantic image, Chapter 6's depth image) and a short vector (Chapter 5's
relative goal; Chapter 6's tracker and target state) through one trunk that the
actor and the critic share: three convolution layers and one fully connected
layer. :class:`ImageVectorExtractor` is that trunk, as a stable-baselines3
features extractor for a ``Dict`` observation, so that SB3's ``MultiInputPolicy``
puts the actor's and the critic's own layers on top (``net_arch``) and shares
the trunk between them (SB3's default for PPO).

Where the vector joins the image differs between the two figures: in Fig 5.4
the relative goal enters the trunk with the image, so it passes through the
trunk's fully connected layer (``vector_through_fc=True``); in Fig 6.8 the
state is concatenated after it (``False``), before the actor's and critic's
layers.

The convolutions are the DQN-Atari stack (8x8 stride 4, 4x4 stride 2, 3x3
stride 1; 32, 64, 64 channels, ReLU): the thesis gives the layer count, not
the sizes, so the sizes are ours. SB3 scales a ``uint8`` image to [0, 1]
before it gets here; the vector is multiplied by ``vector_scale`` (metres to
tens of metres for Chapter 5's goal, so that both inputs are of order one).
"""

from __future__ import annotations

import gymnasium as gym
import torch
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor
from torch import nn

from ..runtime import configure_torch

configure_torch()


class ImageVectorExtractor(BaseFeaturesExtractor):
    """3 conv layers + 1 FC on ``obs[image_key]`` ``(1, H, W)``, joined with ``obs[vector_key]``.

    Output size: ``fc_size`` when the vector goes through the FC layer (Fig 5.4),
    ``fc_size + len(vector)`` when it is concatenated after it (Fig 6.8)."""

    def __init__(self, observation_space: gym.spaces.Dict, *, image_key: str = "image",
                 vector_key: str = "goal", fc_size: int = 256, vector_through_fc: bool = True,
                 vector_scale: float = 1.0):
        if not isinstance(observation_space, gym.spaces.Dict) or image_key not in observation_space.spaces \
                or vector_key not in observation_space.spaces:
            raise ValueError(f"ImageVectorExtractor needs a Dict observation with keys {image_key!r} and "
                             f"{vector_key!r}, got {observation_space}")
        image_space, vector_space = observation_space[image_key], observation_space[vector_key]
        if len(image_space.shape) != 3:
            raise ValueError(f"obs[{image_key!r}] must be (channels, H, W), got shape {image_space.shape}")
        n_vector = int(vector_space.shape[0])
        out = fc_size if vector_through_fc else fc_size + n_vector
        super().__init__(observation_space, features_dim=out)
        self.image_key, self.vector_key = image_key, vector_key
        self.vector_through_fc, self.vector_scale = vector_through_fc, float(vector_scale)
        self.conv = nn.Sequential(
            nn.Conv2d(image_space.shape[0], 32, kernel_size=8, stride=4), nn.ReLU(),
            nn.Conv2d(32, 64, kernel_size=4, stride=2), nn.ReLU(),
            nn.Conv2d(64, 64, kernel_size=3, stride=1), nn.ReLU(),
            nn.Flatten(),
        )
        with torch.no_grad():
            n_flat = int(self.conv(torch.zeros(1, *image_space.shape)).shape[1])
        self.fc = nn.Sequential(nn.Linear(n_flat + (n_vector if vector_through_fc else 0), fc_size), nn.ReLU())

    def forward(self, observations: dict[str, torch.Tensor]) -> torch.Tensor:
        image = self.conv(observations[self.image_key].float())
        vector = observations[self.vector_key].float() * self.vector_scale
        if self.vector_through_fc:
            return self.fc(torch.cat([image, vector], dim=1))
        return torch.cat([self.fc(image), vector], dim=1)
