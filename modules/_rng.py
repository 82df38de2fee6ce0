"""Random draws that follow a ``torch.Generator`` whatever device the result lives on.

Torch refuses a CPU generator for a CUDA draw (and the reverse), yet callers hold one
generator for a whole run. Drawing on the generator's device and moving the result keeps
every draw reproducible from that single generator, on CPU and CUDA alike.
"""

from __future__ import annotations

import torch


def _draw(sample, *args, generator: torch.Generator | None, device: torch.device, **kwargs):
    """``sample(*args)`` drawn on the generator's device, then moved to ``device``."""
    draw_on = device if generator is None else generator.device
    return sample(*args, generator=generator, device=draw_on, **kwargs).to(device)


def randn(
    shape: tuple[int, ...],
    *,
    generator: torch.Generator | None,
    device: torch.device,
    dtype: torch.dtype = torch.float32,
) -> torch.Tensor:
    """Standard normal draws of ``shape`` on ``device``."""
    return _draw(torch.randn, shape, generator=generator, device=device, dtype=dtype)


def rand(
    shape: tuple[int, ...],
    *,
    generator: torch.Generator | None,
    device: torch.device,
    dtype: torch.dtype = torch.float32,
) -> torch.Tensor:
    """Uniform ``[0, 1)`` draws of ``shape`` on ``device``."""
    return _draw(torch.rand, shape, generator=generator, device=device, dtype=dtype)


def randint(
    high: int, shape: tuple[int, ...], *, generator: torch.Generator | None, device: torch.device
) -> torch.Tensor:
    """Uniform integers in ``[0, high)`` of ``shape`` on ``device``."""
    return _draw(torch.randint, high, shape, generator=generator, device=device)


def randperm(n: int, *, generator: torch.Generator | None, device: torch.device) -> torch.Tensor:
    """A random permutation of ``range(n)`` on ``device``."""
    return _draw(torch.randperm, n, generator=generator, device=device)


def generator_on(device: torch.device, generator: torch.Generator | None) -> torch.Generator | None:
    """A generator that draws directly on ``device``, derived deterministically from ``generator``.

    Training draws fresh noise every batch; a generator on the model's device avoids a
    host-to-device copy per batch. It is seeded from ``generator``, so the run stays
    reproducible from the caller's generator alone.
    """
    if generator is None or generator.device == device:
        return generator
    seed = int(torch.randint(0, 2**62, (1,), generator=generator, device=generator.device))
    return torch.Generator(device=device).manual_seed(seed)


def multinomial(
    weights: torch.Tensor, n: int, *, generator: torch.Generator | None, device: torch.device
) -> torch.Tensor:
    """``n`` indices drawn with replacement with probabilities ``weights`` ``[k]``."""
    draw_on = weights.device if generator is None else generator.device
    picks = torch.multinomial(weights.to(draw_on), n, replacement=True, generator=generator)
    return picks.to(device)
