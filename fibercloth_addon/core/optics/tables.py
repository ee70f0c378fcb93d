"""Tabulated far-field BCSDF of a fiber, baked by the Monte-Carlo tracer.

Convention (d'Eon et al. 2011; Marschner et al. 2003): outgoing radiance
L_o(w_o) = integral S(w_i, w_o) L_i(w_i) cos(theta_i) dw_i, with directions in the
fiber frame (axis z; theta the longitudinal angle from the normal plane, phi the
azimuth) pointing away from the fiber. Light arrives from azimuth phi_i = 0; the fiber
is rotated by psi about its axis. Integrated over the offset, with W(w_i) the
profile's projected width and D its (equivalent) diameter:

    S(w_i, w_o) = W(w_i) p(w_o | w_i) / (D cos theta_o),

p the fraction of the intercepted power scattered per steradian. This form is
reciprocal, S(w_i, w_o) = S(w_o, w_i), because W cos(theta_i) p is the differential
scattering cross-section per unit length. The albedo (energy) per incidence is
integral p dw_o = fraction of the intercepted light that leaves; 1 without absorption.

Tables bin the exit direction uniformly in sin(theta_o) in [-1, 1] and phi_o in
[-pi, pi), and hold nodes in incidence: theta_i at the exit grid's bin centres (so
reciprocity can be checked node to node) and psi over the range the profile's symmetry
leaves (none for a circle; [0, pi/k] for a k-fold mirror-symmetric profile).
"""

from __future__ import annotations

import hashlib
import json
import math
import zipfile
from dataclasses import dataclass
from pathlib import Path
from typing import Optional

import numpy as np

from ..base.cache_entries import CorruptEntry
from ..base.errors import InputError, WorkError
from ..base.file_checks import check_zip
from ..base.storage import atomic_write
from .quality import exit_bin_solid_angle, exit_bins, phi_centres, sin_theta_centres


@dataclass
class Table:
    """A baked BCSDF: ``values`` (n_theta_i, n_psi, n_theta_o, n_phi_o, 3) in 1/sr,
    ``orders`` (4, ...) the same split by scattering order, ``stderr`` the Monte-Carlo
    standard error of ``values``, ``albedo`` (n_theta_i, n_psi, 3) and its split
    ``albedo_orders`` (4, n_theta_i, n_psi, 3), ``width`` (n_theta_i, n_psi) the
    projected width W / D; ``meta`` records every input. ``guided`` (n_theta_i, n_psi)
    is the energy per hit that leaves the far field guided along the fiber (wool's
    cuticle ratchet, ``tracer.GUIDED_SIGMAS``; mean of RGB): not absorbed, but carried
    down the fiber - what a volume of such fibers still scatters (zeros if none)."""

    theta_i: np.ndarray
    psi: np.ndarray
    values: np.ndarray
    orders: np.ndarray
    stderr: np.ndarray
    albedo: np.ndarray
    albedo_orders: np.ndarray
    width: np.ndarray
    meta: dict
    guided: Optional[np.ndarray] = None

    def __post_init__(self) -> None:
        if self.guided is None:
            self.guided = np.zeros(np.shape(self.width), dtype=np.float32)

    @property
    def n_theta_o(self) -> int:
        return self.values.shape[2]

    @property
    def n_phi_o(self) -> int:
        return self.values.shape[3]

    def exit_bin_centres(self) -> tuple[np.ndarray, np.ndarray]:
        """theta_o and phi_o at the exit bin centres (rad)."""
        return np.arcsin(sin_theta_centres(self.n_theta_o)), phi_centres(self.n_phi_o)

    def bin_solid_angle(self) -> float:
        """Solid angle of one exit bin (sr); bins are equal-area."""
        return exit_bin_solid_angle(self.n_theta_o, self.n_phi_o)

    def eval(self, theta_i, psi, theta_o, phi_o) -> np.ndarray:
        """S(w_i, w_o) in 1/sr (RGB, shape (..., 3)) for broadcastable angle arrays (rad).

        Symmetry folds any psi and negative theta_i onto the stored nodes; incidence is
        interpolated linearly (in sin theta_i and psi), exit directions are binned.
        NaN or infinite angles are refused (``InputError`` naming the argument).
        """
        named = {"theta_i": theta_i, "psi": psi, "theta_o": theta_o, "phi_o": phi_o}
        arrays = {k: np.asarray(v, dtype=np.float64) for k, v in named.items()}
        for name, array in arrays.items():
            if not np.all(np.isfinite(array)):
                raise InputError(f"Table.eval: {name} has NaN or infinite angles")
        theta_i, psi, theta_o, phi_o = np.broadcast_arrays(*arrays.values())
        if self.meta["z_symmetric"]:
            flip = theta_i < 0.0
            theta_i, theta_o = np.abs(theta_i), np.where(flip, -theta_o, theta_o)
        psi, mirrored = fold_psi(psi, self.meta["rotation_order"], self.meta["mirror"])
        phi_o = np.where(mirrored, -phi_o, phi_o)
        to, po = exit_bins(np.sin(theta_o), phi_o, self.n_theta_o, self.n_phi_o)
        ti0, ti1, fti = bracket(np.sin(self.theta_i), np.sin(theta_i))
        if len(self.psi) == 1:
            pj0 = pj1 = np.zeros_like(ti0)
            fpj = np.zeros(theta_i.shape)
        else:
            pj0, pj1, fpj = bracket(self.psi, psi)
        v = self.values
        out = (
            ((1 - fti) * (1 - fpj))[..., None] * v[ti0, pj0, to, po]
            + ((1 - fti) * fpj)[..., None] * v[ti0, pj1, to, po]
            + (fti * (1 - fpj))[..., None] * v[ti1, pj0, to, po]
            + (fti * fpj)[..., None] * v[ti1, pj1, to, po]
        )
        return out

    def arrays(self) -> dict[str, np.ndarray]:
        """The table's arrays by name (what ``save`` stores and the checksum covers)."""
        return {k: getattr(self, k) for k in TABLE_ARRAYS}

    def checksum(self) -> str:
        """SHA-256 of the arrays' shapes, dtypes and bytes, and of the metadata."""
        digest = hashlib.sha256()
        for name, array in self.arrays().items():
            digest.update(f"{name}{array.shape}{array.dtype}".encode())
            digest.update(np.ascontiguousarray(array).tobytes())
        digest.update(
            json.dumps(
                {k: v for k, v in self.meta.items() if k != "cache"}, sort_keys=True
            ).encode()
        )
        return digest.hexdigest()

    def save(self, path: "str | Path") -> Path:
        """Write the table as .npz atomically (a crash never leaves a partial file),
        with its checksum; only finite tables are written."""
        self.check_finite()
        meta = {k: v for k, v in self.meta.items() if k != "cache"}
        table = Table(meta=meta, **self.arrays())
        return atomic_write(
            path,
            lambda handle: np.savez_compressed(
                handle,
                **table.arrays(),
                meta=np.array(json.dumps(meta)),
                checksum=np.array(table.checksum()),
            ),
            check_zip,
        )

    def check_finite(self) -> None:
        """Raise ``WorkError`` if any array holds NaN or inf (nothing non-finite is cached)."""
        for name, array in self.arrays().items():
            if not np.all(np.isfinite(array)):
                raise WorkError(f"non-finite value in the table's {name}")

    @staticmethod
    def load(path: "str | Path", key: Optional[str] = None) -> "Table":
        """Read a table written by ``save`` and verify it: its checksum, that its
        arrays are finite and consistently shaped, and (``key``) that it is the entry
        asked for. Raises ``CorruptEntry`` naming what is wrong."""
        try:
            with np.load(path, allow_pickle=False) as data:
                arrays = {k: data[k] for k in TABLE_ARRAYS}
                meta = json.loads(str(data["meta"]))
                stored = str(data["checksum"])
        except (OSError, ValueError, KeyError, EOFError, zipfile.BadZipFile) as error:
            raise CorruptEntry(
                f"{Path(path).name}: unreadable ({type(error).__name__}: {error})"
            ) from None
        table = Table(meta=meta, **arrays)
        if table.checksum() != stored:
            raise CorruptEntry(f"{Path(path).name}: checksum mismatch")
        if key is not None and meta.get("key") != key:
            raise CorruptEntry(
                f"{Path(path).name}: holds the entry {meta.get('key')!r}, not {key!r}"
            )
        n_ti, n_psi = len(table.theta_i), len(table.psi)
        if (
            table.values.ndim != 5
            or table.values.shape[:2] != (n_ti, n_psi)
            or table.orders.shape[1:] != table.values.shape
            or table.width.shape != (n_ti, n_psi)
            or table.guided.shape != (n_ti, n_psi)
        ):
            raise CorruptEntry(f"{Path(path).name}: inconsistent array shapes")
        try:
            table.check_finite()
        except WorkError as error:
            raise CorruptEntry(f"{Path(path).name}: {error}") from None
        return table


TABLE_ARRAYS = (
    "theta_i",
    "psi",
    "values",
    "orders",
    "stderr",
    "albedo",
    "albedo_orders",
    "width",
    "guided",
)
TABLE_FORMAT = 2  # part of bake keys (not of trace seeds): 2 added ``guided``


def fold_psi(psi: np.ndarray, rotation_order: int, mirror: bool) -> tuple[np.ndarray, np.ndarray]:
    """Map psi onto the stored range by the profile's symmetry; returns (psi, mirrored)
    where ``mirrored`` means phi_o must be negated (mirror image y -> -y)."""
    if rotation_order == 0:
        return np.zeros_like(psi), np.zeros(psi.shape, dtype=bool)
    period = 2.0 * math.pi / rotation_order
    folded = np.mod(psi, period)
    if not mirror:
        return folded, np.zeros(psi.shape, dtype=bool)
    mirrored = folded > period / 2.0
    return np.where(mirrored, period - folded, folded), mirrored


def bracket(nodes: np.ndarray, x: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Indices i0, i1 and weight f for linear interpolation on sorted ``nodes`` (clamped)."""
    x = np.clip(x, nodes[0], nodes[-1])
    i1 = (
        np.clip(np.searchsorted(nodes, x), 1, len(nodes) - 1)
        if len(nodes) > 1
        else np.zeros(x.shape, int)
    )
    i0 = np.maximum(i1 - 1, 0)
    span = np.where(nodes[i1] > nodes[i0], nodes[i1] - nodes[i0], 1.0)
    return i0, i1, np.clip((x - nodes[i0]) / span, 0.0, 1.0)
