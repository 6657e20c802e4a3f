"""Node sets: regular grid, perturbed grid, random, or the points of a mesh file.

Every layout starts from the domain's mapped grid (``Domain.structured_grid``), so a FEM mesh and
a meshfree node set of one scene share their nodes. Each node knows the boundary parts it lies on
(``NodeSet.boundary``), and nodal volumes (Voronoi cells clipped to the domain) are available to
every method (``NodeSet.volumes``).
"""

from __future__ import annotations

import contextlib
import io
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path

import numpy as np
import shapely

from .errors import SceneError
from .geometry import Domain, QuadDomain

__all__ = ["NodeSet", "make_nodes", "NODE_KINDS"]

NODE_KINDS = ("grid", "perturbed", "random", "file")


@dataclass(frozen=True, eq=False)
class NodeSet:
    """Nodes of one scene.

    points: (n, 2). spacing: the nominal nodal spacing h. boundary: part name -> indices of the
    nodes on that part (a corner node is on two parts). cells: ("quad", (nc, 4)) for grid and
    perturbed layouts of mapped domains, the file's ("triangle" | "quad", cells) for mesh files,
    else None; FEM builds its mesh from them, meshfree methods may ignore them.
    """

    points: np.ndarray
    kind: str
    spacing: float
    domain: Domain = field(repr=False)
    boundary: dict[str, np.ndarray] = field(repr=False)
    cells: tuple[str, np.ndarray] | None = field(default=None, repr=False)

    def __len__(self) -> int:
        return len(self.points)

    @cached_property
    def on_boundary(self) -> np.ndarray:
        """Boolean mask (n,) of nodes on any boundary part."""
        mask = np.zeros(len(self.points), bool)
        for idx in self.boundary.values():
            mask[idx] = True
        return mask

    @cached_property
    def volumes(self) -> np.ndarray:
        """Area of each node's Voronoi cell clipped to the domain, shape (n,). Sums to the area
        of the domain's polygonal outline."""
        return voronoi_cells(self.points, self.domain)[1]


def voronoi_cells(points: np.ndarray, domain: Domain) -> tuple[np.ndarray, np.ndarray]:
    """Voronoi cells of ``points`` (n, 2) clipped to the domain outline: (polygons (n,), areas (n,)).

    Cells come from qhull (scipy.spatial.Voronoi, options Qbb Qc Qz, robust for the co-circular
    points of regular grids), made finite by a far ring of ghost points, then intersected with
    the domain (shapely). The cells tile the outline: their areas sum to its area.
    """
    from scipy.spatial import Voronoi

    points = np.asarray(points, float)
    x0, y0, x1, y1 = domain.shape.bounds
    c = np.array([(x0 + x1) / 2, (y0 + y1) / 2])
    R = 10.0 * max(x1 - x0, y1 - y0)
    ang = np.linspace(0, 2 * np.pi, 16, endpoint=False)
    ghosts = c + R * np.column_stack([np.cos(ang), np.sin(ang)])
    vor = Voronoi(np.vstack([points, ghosts]))
    regions = [vor.regions[r] for r in vor.point_region[: len(points)]]
    sizes = np.array([len(r) for r in regions])
    flat = np.concatenate(regions)
    if np.any(flat < 0) or np.any(sizes < 3):
        raise ValueError("Voronoi cell construction failed (unbounded or degenerate cell)")
    coords = vor.vertices[flat]
    rings = shapely.linearrings(coords, indices=np.repeat(np.arange(len(points)), sizes))
    cells = shapely.polygons(rings)
    clipped = shapely.intersection(cells, domain.shape)
    return clipped, shapely.area(clipped)


def tag_boundary(points: np.ndarray, domain: Domain, tol: float) -> dict[str, np.ndarray]:
    """Indices of points within ``tol`` of each boundary part."""
    return {
        name: np.flatnonzero(domain.part_distance(name, points) <= tol) for name in domain.parts
    }


def _boundary_mask(points: np.ndarray, domain: Domain, tol: float) -> np.ndarray:
    mask = np.zeros(len(points), bool)
    for idx in tag_boundary(points, domain, tol).values():
        mask[idx] = True
    return mask


def make_nodes(
    domain: Domain,
    kind: str,
    spacing: float,
    jitter: float = 0.0,
    seed: int = 0,
    file: str | None = None,
) -> NodeSet:
    """Build a node set.

    grid: the mapped grid. perturbed: interior grid nodes moved by a uniform random offset of at
    most ``jitter * spacing`` per coordinate (seeded), boundary nodes kept. random: as many
    interior points as the grid has, uniformly random but no two closer than spacing/2 (seeded
    dart throwing), at least spacing/4 from the boundary, plus the grid's boundary nodes. file: the points of a
    mesh file read with meshio (z dropped).
    """
    tol = 1e-9 * spacing
    cells = None
    if kind in ("grid", "perturbed", "random"):
        points, quads = domain.structured_grid(spacing)
        points = points.copy()
        on_bnd = _boundary_mask(points, domain, tol)
        rng = np.random.default_rng(seed)
        if kind == "perturbed":
            shift = rng.uniform(-jitter * spacing, jitter * spacing, size=points.shape)
            points[~on_bnd] += shift[~on_bnd]
            if quads is not None:
                cells = ("quad", quads)
        elif kind == "random":
            if isinstance(domain, QuadDomain):
                boundary, n_inner = points[on_bnd], int((~on_bnd).sum())  # as many nodes as the grid
            else:  # graded or irregular layouts: about one node per spacing^2
                boundary = domain.boundary_points(spacing)
                perimeter = sum(c.length for c in domain.parts.values())
                n_inner = max(0, int(round(domain.area / spacing**2 - 0.5 * perimeter / spacing)))
            inner = _random_interior(domain, n_inner, spacing, rng, fixed=boundary)
            points = np.vstack([boundary, inner])
        elif quads is not None:
            cells = ("quad", quads)
    elif kind == "file":
        points, cells = _read_mesh_file(file)
        tol = 1e-6 * spacing
    else:
        raise SceneError("nodes.kind", kind, NODE_KINDS)
    return NodeSet(points, kind, float(spacing), domain, tag_boundary(points, domain, tol), cells)


def _random_interior(
    domain: Domain, n: int, spacing: float, rng: np.random.Generator, fixed: np.ndarray | None = None,
    min_dist: float = 0.5,
) -> np.ndarray:
    """n random points in the domain, no two closer than ``min_dist * spacing`` (nor to the
    ``fixed`` points), and at least spacing/4 from the boundary.

    Random sequential dart throwing, batched: each round draws candidates, drops those too close
    to accepted points (KD-tree), and of two close candidates in a round keeps the first.
    """
    from scipy.spatial import cKDTree

    x0, y0, x1, y1 = domain.bbox
    r = min_dist * spacing
    accepted = np.zeros((0, 2)) if fixed is None else np.asarray(fixed, float)
    n_fixed = len(accepted)
    for _ in range(200):
        need = n - (len(accepted) - n_fixed)
        if need <= 0:
            break
        cand = rng.uniform([x0, y0], [x1, y1], size=(2 * need + 16, 2))
        cand = cand[shapely.contains_xy(domain.shape, cand[:, 0], cand[:, 1])]
        dist = np.min(np.column_stack([domain.part_distance(p, cand) for p in domain.parts]), axis=1)
        cand = cand[dist > 0.25 * spacing]
        if len(accepted):
            d, _ = cKDTree(accepted).query(cand, k=1)
            cand = cand[d >= r]
        pairs = cKDTree(cand).query_pairs(r, output_type="ndarray")
        keep = np.ones(len(cand), bool)
        keep[pairs.max(axis=1) if len(pairs) else []] = False
        accepted = np.vstack([accepted, cand[keep][:need]])
    else:
        raise SceneError("nodes.spacing", spacing, "a spacing at which random nodes fit the domain",
                         f"leaves no room for {n} random nodes {r:g} apart")
    return accepted[n_fixed:]


def _read_mesh_file(file: str | None) -> tuple[np.ndarray, tuple[str, np.ndarray] | None]:
    import meshio

    path = Path(file or "")
    if not file or not path.is_file():
        raise SceneError("nodes.file", file, "the path of an existing mesh file", "does not exist")
    try:
        with contextlib.redirect_stdout(io.StringIO()):  # meshio prints blank lines while reading
            mesh = meshio.read(path)
    except (Exception, SystemExit) as exc:  # meshio raises many kinds, and calls sys.exit on a garbled .vtu
        raise SceneError("nodes.file", file, "a mesh file meshio can read", f"cannot be read ({exc!r})") from None
    points = np.asarray(mesh.points, float)
    if points.ndim != 2 or len(points) == 0 or points.shape[1] < 2:
        raise SceneError("nodes.file", file, "a mesh file with at least one point", "has no points")
    points = points[:, :2].copy()
    bad = ~np.all(np.isfinite(points), axis=1)
    if bad.any():
        raise SceneError("nodes.file", file, "finite point coordinates",
                         f"has {int(bad.sum())} points with a non-finite coordinate (point {int(np.argmax(bad))})")
    if len(points) < 3:
        raise SceneError("nodes.file", file, "at least 3 points (a 2D node set)", f"has {len(points)}")
    from scipy.spatial import cKDTree

    d, j = cKDTree(points).query(points, k=2)
    scale = float(np.ptp(points, axis=0).max()) or 1.0
    dup = np.flatnonzero(d[:, 1] <= 1e-12 * scale)
    if len(dup):
        raise SceneError("nodes.file", file, "distinct points",
                         f"has {len(dup)} points that coincide with another (point {int(dup[0])} = point "
                         f"{int(j[dup[0], 1])} at {points[dup[0]].tolist()})")
    cells = None
    for block in mesh.cells:
        if block.type in ("triangle", "quad"):
            cells = (block.type, np.asarray(block.data))
            break
    return points, cells
