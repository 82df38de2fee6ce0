"""Training throughput of ``fit_goal_model`` vs a bare PyTorch loop on the same VAE network.

Both train the same networks (copies of one freshly built ``GaussianVAE``'s encoder and
decoder) on the same data with the same loss (Gaussian NLL summed over the batch + beta *
KL averaged over it), Adam, and a fresh shuffle per epoch. Trials alternate between the two
so that load from other processes hits both alike; the reported ratio is the median of the
per-trial ratios. Goal: ``fit_goal_model`` >= 0.9x the bare loop's samples/s.

Data: 3717 points (the size of the paper's ``dots`` archive) uniform over the free space of
the ``dots`` map (geometry from the original implementation), settings of the paper's
``dots`` VAE (latent 2, hidden [64, 64], batch 1024, beta 10).

Usage: ``python bench/vae_throughput.py [--device cuda] [--epochs 40] [--trials 7]``.
Exits 1 when a ratio is below the goal.
"""

from __future__ import annotations

import argparse
import copy
import functools
import math
import statistics
import sys
import time

import torch

from agrl.modules import GaussianVAE, VAELoss, fit_goal_model

GOAL_RATIO = 0.9
DOTS_FREE = ((27.0, 563.0), (42.0, 552.0))
DOTS_OBSTACLES = ((126, 105), (503, 118), (356, 195), (85, 254), (427, 373), (185, 395), (336, 500))
DOTS_RADIUS = 54.0
_LOG_2PI = math.log(2 * math.pi)


def dots_like_points(n: int, generator: torch.Generator) -> torch.Tensor:
    """``n`` points uniform over the free part of the dots map (rejection sampling)."""
    (x0, x1), (y0, y1) = DOTS_FREE
    centres = torch.tensor(DOTS_OBSTACLES, dtype=torch.float32)
    kept: list[torch.Tensor] = []
    count = 0
    while count < n:
        u = torch.rand(4 * n, 2, generator=generator)
        points = torch.stack([x0 + (x1 - x0) * u[:, 0], y0 + (y1 - y0) * u[:, 1]], -1)
        free = (torch.cdist(points, centres) > DOTS_RADIUS).all(-1)
        kept.append(points[free])
        count += int(free.sum())
    return torch.cat(kept)[:n]


def bare_loop(
    encoder: torch.nn.Module,
    decoder: torch.nn.Module,
    goals: torch.Tensor,
    *,
    epochs: int,
    batch_size: int,
    lr: float,
    beta: float,
    generator: torch.Generator,
) -> None:
    """The reference: a plain PyTorch VAE training loop, no framework code."""
    data = (goals - goals.mean(0)) / goals.std(0, correction=0)
    optimizer = torch.optim.Adam([*encoder.parameters(), *decoder.parameters()], lr=lr)
    n = data.shape[0]
    for _ in range(epochs):
        order = torch.randperm(n, generator=generator, device=generator.device).to(data.device)
        for start in range(0, n, batch_size):
            x = data[order[start : start + batch_size]]
            z_loc, z_log_var = encoder(x)
            eps = torch.randn(z_loc.shape, generator=generator, device=generator.device)
            z = z_loc + torch.exp(0.5 * z_log_var) * eps.to(x.device)
            loc, log_var = decoder(z)
            nll = 0.5 * ((x - loc).pow(2) * torch.exp(-log_var) + log_var + _LOG_2PI).sum()
            kl = 0.5 * (z_loc.pow(2) + z_log_var.exp() - 1 - z_log_var).sum(-1).mean()
            loss = nll + beta * kl
            optimizer.zero_grad(set_to_none=True)
            loss.backward()
            optimizer.step()
        # Read the loss back once per epoch, as fit_goal_model does.
        loss.item()


def train_ours(template: GaussianVAE, goals: torch.Tensor, settings: dict) -> None:
    """``fit_goal_model`` + ``VAELoss`` on a copy of ``template``."""
    vae = copy.deepcopy(template)
    generator = torch.Generator(goals.device).manual_seed(1)
    fit_goal_model(vae, VAELoss(vae, beta=10.0), goals, generator=generator, **settings)


def train_bare(template: GaussianVAE, goals: torch.Tensor, settings: dict) -> None:
    """:func:`bare_loop` on copies of ``template``'s encoder and decoder networks."""
    encoder = copy.deepcopy(template.encoder.module)
    decoder = copy.deepcopy(template.decoder.module)
    generator = torch.Generator(goals.device).manual_seed(1)
    bare_loop(encoder, decoder, goals, beta=10.0, generator=generator, **settings)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--device", default="cpu")
    parser.add_argument("--epochs", type=int, default=40, help="epochs per timed trial")
    parser.add_argument("--trials", type=int, default=7, help="alternating trials per loop")
    parser.add_argument("--batch-sizes", type=int, nargs="+", default=[1024, 256])
    parser.add_argument("--threads", type=int, default=1, help="torch CPU threads")
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    device = torch.device(args.device)
    goals = dots_like_points(3717, torch.Generator().manual_seed(0)).to(device)
    n = goals.shape[0]
    print(
        f"device={device} threads={torch.get_num_threads()} samples/epoch={n} "
        f"epochs/trial={args.epochs} trials={args.trials}"
    )
    ok = True
    for batch_size in args.batch_sizes:
        torch.manual_seed(0)
        template = GaussianVAE(goal_dim=2, latent_dim=2, hidden_sizes=[64, 64]).to(device)
        settings = {"epochs": args.epochs, "batch_size": batch_size, "lr": 1e-4}

        loops = {
            "fit_goal_model": functools.partial(train_ours, template, goals, settings),
            "bare": functools.partial(train_bare, template, goals, settings),
        }
        for run in loops.values():  # warm-up: allocator, kernels, thread pools
            run()
        rates: dict[str, list[float]] = {name: [] for name in loops}
        for trial in range(args.trials):
            # Alternate which loop goes first, so neither always runs right after the other.
            for name in sorted(loops, reverse=bool(trial % 2)):
                run = loops[name]
                if device.type == "cuda":
                    torch.cuda.synchronize()
                start = time.perf_counter()
                run()
                if device.type == "cuda":
                    torch.cuda.synchronize()
                rates[name].append(args.epochs * n / (time.perf_counter() - start))
        ratio = statistics.median(
            a / b for a, b in zip(rates["fit_goal_model"], rates["bare"], strict=True)
        )
        ok &= ratio >= GOAL_RATIO
        ours, bare = (statistics.median(rates[name]) for name in ("fit_goal_model", "bare"))
        print(
            f"batch {batch_size:5d}: fit_goal_model {ours:9.0f} samples/s | "
            f"bare loop {bare:9.0f} samples/s | "
            f"ratio {ratio:.3f} (goal >= {GOAL_RATIO}) {'ok' if ratio >= GOAL_RATIO else 'BELOW'}"
        )
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
