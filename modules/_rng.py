"""Random draws that follow a ``torch.Generator`` whatever device the result lives on.

Torch refuses a CPU generator for a CUDA draw (and the reverse), yet callers hold one
generator for a whole run. Drawing on the generator's device and moving the result keeps
every draw reproducible from that single generator, on CPU and CUDA alike.
"""

from __future__ import annotations

import torch


def _draw_device(generator: torch.Generator | None, device: torch.device) -> torch.device:
    return device if generator is None else generator.device


def randn(
    shape: tuple[int, ...],
    *,
    generator: torch.Generator | None,
    device: torch.device,
    dtype: torch.dtype = torch.float32,
) -> torch.Tensor:
    """Standard normal draws of ``shape`` on ``device``."""
    draw_on = _draw_device(generator, device)
    return torch.randn(shape, generator=generator, device=draw_on, dtype=dtype).to(device)


def rand(
    shape: tuple[int, ...],
    *,
    generator: torch.Generator | None,
    device: torch.device,
    dtype: torch.dtype = torch.float32,
) -> torch.Tensor:
    """Uniform ``[0, 1)`` draws of ``shape`` on ``device``."""
    draw_on = _draw_device(generator, device)
    return torch.rand(shape, generator=generator, device=draw_on, dtype=dtype).to(device)


def randint(
    high: int,
    shape: tuple[int, ...],
    *,
    generator: torch.Generator | None,
    device: torch.device,
) -> torch.Tensor:
    """Uniform integers in ``[0, high)`` of ``shape`` on ``device``."""
    draw_on = _draw_device(generator, device)
    return torch.randint(high, shape, generator=generator, device=draw_on).to(device)


def randperm(n: int, *, generator: torch.Generator | None, device: torch.device) -> torch.Tensor:
    """A random permutation of ``range(n)`` on ``device``."""
    return torch.randperm(n, generator=generator, device=_draw_device(generator, device)).to(device)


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
