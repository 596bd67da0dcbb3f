"""An occupancy grid over the scene cube that tells where density is, so that the few samples a
ray can afford on a CPU go where the surfaces are.

The grid keeps an exponential moving average of the field's density at random points of each
cell (refreshed every few steps, as instant-ngp does). A ray is sampled by evaluating the grid
(cheap: a lookup, not the network) at many uniform points, turning the opacity this implies
into a PDF, and drawing a fixed number of samples from it, plus a few uniform ones that keep
exploring: dense [R, S] tensors, no packed samples.
"""

from __future__ import annotations

from collections.abc import Callable

import torch
from torch import nn

from pvlff.model.rendering import render_weights, sample_pdf, stratified_bins


class OccupancyGrid(nn.Module):
    def __init__(self, resolution: int, decay: float, points_per_cell: int, refresh_fraction: float):
        super().__init__()
        self.resolution, self.decay, self.points_per_cell = resolution, decay, points_per_cell
        self.refresh_fraction = refresh_fraction
        self.register_buffer("density", torch.zeros(resolution, resolution, resolution))
        self.register_buffer("updates", torch.zeros((), dtype=torch.long))

    @torch.no_grad()
    def update(self, density_fn: Callable[[torch.Tensor], torch.Tensor]) -> None:
        """Decay every cell, then refresh a random `refresh_fraction` of them (all of them the
        first time) with the density at random points inside; density_fn maps normalised points
        [P, 3] in [0, 1]^3 to densities [P]."""
        r = self.resolution
        total = r**3
        first = self.updates == 0
        count = total if first else max(1, round(self.refresh_fraction * total))
        flat_ids = torch.arange(total) if count == total else torch.randperm(total)[:count]
        cells = torch.stack([flat_ids // (r * r), (flat_ids // r) % r, flat_ids % r], -1)
        cells = cells.repeat_interleave(self.points_per_cell, 0).to(self.density)
        points = (cells + torch.rand_like(cells)) / r
        new = density_fn(points).reshape(-1, self.points_per_cell).amax(1)
        flat = self.density.view(-1)
        if not first:
            flat.mul_(self.decay)
        flat[flat_ids] = torch.maximum(flat[flat_ids], new)
        self.updates += 1

    def lookup(self, points: torch.Tensor) -> torch.Tensor:
        """Grid density at normalised points [..., 3] (nearest cell)."""
        idx = (points.clamp(0, 1 - 1e-6) * self.resolution).long()
        return self.density[idx[..., 0], idx[..., 1], idx[..., 2]]

    @torch.no_grad()
    def sample(
        self,
        origins: torch.Tensor,
        dirs: torch.Tensor,
        near: torch.Tensor,
        far: torch.Tensor,
        to_unit: Callable[[torch.Tensor], torch.Tensor],
        probes: int,
        samples: int,
        uniform: int,
        jitter: bool,
        max_sigma: float,
    ) -> torch.Tensor:
        """[R, samples + uniform + 1] sorted bin edges: `samples` drawn from the grid's opacity
        along each ray, `uniform` spread evenly, so empty-looking space is still visited.

        The grid's density is capped at max_sigma (1/m): a cell holds a surface somewhere inside
        it, and its full density would stop the ray at the cell's front face, piling every sample
        there, in front of the surface (the field then learns a shell in front of it)."""
        probe_edges = stratified_bins(near, far, probes, jitter=False)
        mid = 0.5 * (probe_edges[:, 1:] + probe_edges[:, :-1])
        pts = origins[:, None] + mid[..., None] * dirs[:, None]
        sigma = self.lookup(to_unit(pts)).clamp(max=max_sigma)
        weights = render_weights(sigma, probe_edges, dirs.norm(dim=-1))
        drawn = sample_pdf(probe_edges, weights, samples, jitter)
        even = stratified_bins(near, far, uniform + 1, jitter)  # its `uniform` inner edges
        edges, _ = torch.sort(torch.cat([drawn, even[:, 1:-1]], dim=1), dim=1)
        return edges
