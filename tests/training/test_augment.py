"""Flip augmentation: depth maps, event channels and the angle stay consistent."""

from __future__ import annotations

import torch

from steerfuse.training.augment import flip_pairs, random_flip


def _scene(batch: int, width: int = 9, height: int = 4):
    """An obstacle at column `c` of both depth maps and all event channels, per sample."""
    depth = torch.zeros(batch, 2, height, width)
    events = torch.zeros(batch, 3, height, width)
    cols = torch.arange(batch) % width
    for i, c in enumerate(cols.tolist()):
        depth[i, 0, :, c] = 1.0 + i
        depth[i, 1, :, c] = 2.0 + i
        events[i, :, 1, c] = torch.tensor([3.0, 4.0, 0.5]) * (i + 1)
    steering = torch.linspace(-10, 10, batch)
    return depth, events, steering, cols


def test_flipped_samples_mirror_every_channel_and_negate_the_angle() -> None:
    depth, events, steering, cols = _scene(6)
    flip = torch.tensor([True, False, True, False, False, True])
    d2, e2, s2 = flip_pairs(depth, events, steering, flip)
    width = depth.shape[-1]
    for i in range(6):
        if flip[i]:
            assert torch.equal(d2[i], torch.flip(depth[i], dims=[-1]))
            assert torch.equal(e2[i], torch.flip(events[i], dims=[-1]))
            assert s2[i] == -steering[i]
            col = width - 1 - int(cols[i])
        else:
            assert torch.equal(d2[i], depth[i]) and torch.equal(e2[i], events[i])
            assert s2[i] == steering[i]
            col = int(cols[i])
        # the obstacle is at the same (mirrored) column in both depth maps and all events
        assert torch.nonzero(d2[i, 0, 0]).flatten().tolist() == [col]
        assert torch.nonzero(d2[i, 1, 0]).flatten().tolist() == [col]
        for ch in range(3):
            assert torch.nonzero(e2[i, ch, 1]).flatten().tolist() == [col]
    # flipping twice is the identity
    d3, e3, s3 = flip_pairs(d2, e2, s2, flip)
    assert torch.equal(d3, depth) and torch.equal(e3, events) and torch.equal(s3, steering)


def test_random_flip_probability_and_determinism() -> None:
    depth, events, steering, _ = _scene(4000, width=3, height=2)
    steering = torch.rand(4000) + 1.0  # all positive: a flip shows as a negative angle
    _, _, none = random_flip(depth, events, steering, 0.0, torch.Generator().manual_seed(0))
    _, _, all_ = random_flip(depth, events, steering, 1.0, torch.Generator().manual_seed(0))
    assert torch.equal(none, steering) and torch.equal(all_, -steering)
    _, _, a = random_flip(depth, events, steering, 0.3, torch.Generator().manual_seed(7))
    _, _, b = random_flip(depth, events, steering, 0.3, torch.Generator().manual_seed(7))
    assert torch.equal(a, b)
    fraction = (a < 0).float().mean().item()
    assert 0.27 < fraction < 0.33
