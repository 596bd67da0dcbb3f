"""Rendering: weights of known densities, compositing, sampling, and the occupancy grid."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from data_modules.camera import PINHOLE, intrinsics_from_fov, look_at, pixel_rays
from pvlff.model.occupancy import OccupancyGrid
from pvlff.model.rendering import camera_rays, composite, midpoints, render_weights, sample_pdf, stratified_bins

TILT_SHIFT = np.array([[1.0, 0.0, 0.12], [0.0, 1.0, -0.08], [0.03, -0.05, 1.0]])  # shifted, tilted image plane


@pytest.mark.parametrize("ray_transform", [PINHOLE, TILT_SHIFT], ids=["pinhole", "tilt_shift"])
def test_rays_match_the_scene_camera_convention(ray_transform):
    K = intrinsics_from_fov(16, 12, 70.0)
    pose = look_at(np.array([1.0, 2.0, 1.5]), np.array([3.0, 0.0, 1.0]), np.array([0.0, 0.0, 1.0]))
    o_np, d_np = pixel_rays(K, ray_transform, pose, 12, 16)
    v, u = np.mgrid[0:12, 0:16]
    uv = torch.tensor(np.stack([u + 0.5, v + 0.5], -1).reshape(-1, 2))
    o, d = camera_rays(torch.tensor(K), torch.tensor(ray_transform), torch.tensor(pose).expand(len(uv), 4, 4), uv)
    torch.testing.assert_close(o, torch.tensor(o_np.reshape(-1, 3)))
    torch.testing.assert_close(d, torch.tensor(d_np.reshape(-1, 3)))


def test_a_dense_slab_renders_at_its_planar_depth():
    # rays at several angles hit a slab of high density starting at planar depth 2.5
    n = 4096
    dirs = torch.tensor([[0.0, 0.0, 1.0], [0.3, 0.0, 1.0], [0.2, -0.4, 1.0]], dtype=torch.float64)
    edges = stratified_bins(
        torch.full((3,), 0.5, dtype=torch.float64), torch.full((3,), 5.0, dtype=torch.float64), n, False
    )
    t = midpoints(edges)
    sigma = torch.where((t > 2.5) & (t < 3.5), 1e4, 0.0)
    w = render_weights(sigma, edges, dirs.norm(dim=-1))
    depth = composite(w, t[..., None])[:, 0]
    torch.testing.assert_close(depth, torch.full((3,), 2.5, dtype=torch.float64), atol=2e-3, rtol=0)
    torch.testing.assert_close(w.sum(1), torch.ones(3, dtype=torch.float64))


def test_weights_of_a_thin_medium_follow_beer_lambert():
    edges = stratified_bins(torch.zeros(1), torch.full((1,), 2.0), 200, False)
    w = render_weights(torch.full((1, 200), 0.5), edges, torch.full((1,), 2.0))  # 4 m of path at 0.5 / m
    assert abs(w.sum().item() - (1 - np.exp(-2.0))) < 1e-5


def test_composite_of_a_constant_is_the_opacity_times_it():
    w = torch.rand(5, 7) / 7
    values = torch.tensor([0.2, 0.5, 0.9]).expand(5, 7, 3)
    torch.testing.assert_close(composite(w, values), w.sum(1, keepdim=True) * torch.tensor([0.2, 0.5, 0.9]))


def test_sample_pdf_puts_samples_where_the_weight_is():
    edges = stratified_bins(torch.zeros(2), torch.full((2,), 10.0), 100, False)
    weights = torch.zeros(2, 100)
    weights[:, 40:45] = 1.0  # all weight in t in [4, 4.5]
    new = sample_pdf(edges, weights, 32, jitter=True)
    inner = midpoints(new)
    assert ((inner > 3.9) & (inner < 4.6)).float().mean() > 0.9
    assert (new[:, 1:] >= new[:, :-1]).all() and (new[:, 0] == 0).all() and (new[:, -1] == 10).all()


def test_occupancy_grid_finds_the_surface_and_samples_near_it():
    grid = OccupancyGrid(resolution=16, decay=0.95, points_per_cell=2, refresh_fraction=1.0)
    grid.update(lambda p: torch.where((p[:, 2] > 0.6) & (p[:, 2] < 0.7), 100.0, 0.0))  # a slab at z in [0.6, 0.7]
    assert grid.density[:, :, 10].min() > 0 and grid.density[:, :, :9].max() == 0
    origins = torch.tensor([[0.5, 0.5, 0.05], [0.3, 0.6, 0.05]])
    dirs = torch.tensor([[0.0, 0.0, 1.0], [0.1, 0.0, 1.0]])
    edges = grid.sample(
        origins, dirs, torch.zeros(2), torch.full((2,), 0.9), lambda p: p, 128, 24, 8, jitter=True, max_sigma=16.0
    )
    assert edges.shape == (2, 33)
    z = origins[:, 2:] + midpoints(edges) * dirs[:, 2:]
    assert ((z > 0.55) & (z < 0.75)).float().mean() > 0.6  # most samples on the slab
    grid.update(lambda p: torch.zeros(len(p)))  # the slab fades by the decay, not at once
    assert grid.density[:, :, 10].min() > 50


def test_capped_grid_density_spreads_samples_through_the_occupied_cell():
    # a surface in the middle of the cell z in [0.625, 0.6875]: the whole cell reads as occupied
    torch.manual_seed(0)  # the cell's points are drawn at random: the same draw whatever ran before
    grid = OccupancyGrid(resolution=16, decay=0.95, points_per_cell=4, refresh_fraction=1.0)
    grid.update(lambda p: torch.where(p[:, 2] > 0.656, 500.0, 0.0))
    origins, dirs = torch.tensor([[0.5, 0.5, 0.05]]), torch.tensor([[0.0, 0.0, 1.0]])

    def depths(max_sigma: float) -> torch.Tensor:
        edges = grid.sample(
            origins, dirs, torch.zeros(1), torch.full((1,), 0.9), lambda p: p, 256, 32, 0, False, max_sigma
        )
        return origins[0, 2] + midpoints(edges)[0]

    # the full density stops the grid's ray at the cell's front face: every sample in front of the surface
    assert (depths(float("inf")) > 0.656).float().mean() < 0.1
    # capped so that one cell dims the ray to e^-1, samples reach the surface and the cells behind
    assert (depths(16.0) > 0.656).float().mean() > 0.4


def test_occupancy_refresh_measures_a_fraction_of_the_cells_and_decays_all():
    grid = OccupancyGrid(resolution=8, decay=0.5, points_per_cell=1, refresh_fraction=0.25)
    grid.update(lambda p: torch.ones(len(p)))  # the first refresh measures every cell
    assert (grid.density == 1).all()
    grid.update(lambda p: torch.full((len(p),), 3.0))
    assert (grid.density == 3).sum() == 128 and (grid.density == 0.5).sum() == 512 - 128
