"""Triangle meshes for the surface tests, built from a parametrisation."""

import numpy as np


def grid_mesh(nu: int, nv: int, place, uv_of):
    """A (nu x nv)-quad grid split into triangles: place(s, t) -> xyz and uv_of(s, t)
    -> uv for s, t in [0, 1]; UVs stored per corner."""
    s, t = np.meshgrid(np.linspace(0, 1, nu + 1), np.linspace(0, 1, nv + 1), indexing="ij")
    index = np.arange(s.size).reshape(s.shape)
    positions = np.stack(place(s.ravel(), t.ravel()), axis=1)
    uv_vertex = np.stack(uv_of(s.ravel(), t.ravel()), axis=1)
    a, b = index[:-1, :-1].ravel(), index[1:, :-1].ravel()
    c, d = index[1:, 1:].ravel(), index[:-1, 1:].ravel()
    triangles = np.concatenate([np.stack([a, b, c], 1), np.stack([a, c, d], 1)])
    return positions, triangles, uv_vertex[triangles]
