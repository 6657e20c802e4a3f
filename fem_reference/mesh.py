"""Finite-element meshes built from a run's node set, so that FEM and meshfree runs share nodes.

Rules (``mesh_from_nodes``):

- ``nodes.cells = ("quad", quads)`` (grid / perturbed layouts of mapped domains, quad mesh files):
  Q1/Q2 use the quads as they are (``MeshQuad1``); P1/P2 split every quad into two triangles along
  its shorter diagonal (``MeshTri1``).
- ``nodes.cells = ("triangle", tris)`` (triangle mesh files): ``MeshTri1``; Q elements are a
  ``SceneError``.
- ``nodes.cells = None`` (random nodes, polygons): scipy Delaunay triangulation of the points,
  keeping the triangles whose centroid lies in the domain (and dropping slivers of zero area);
  Q elements are a ``SceneError``.

Curved boundaries (``geometry.Arc`` parts, e.g. the hole of ``plate_with_hole``): P1/Q1 meshes have
straight edges between the boundary vertices (which lie exactly on the arc). With P2/Q2 the mesh is
made isoparametric: ``MeshTri2`` / ``MeshQuad2`` with the mid-edge node of every boundary facet on
an arc moved radially onto the arc, x_m <- c + r (x_m - c) / |x_m - c| (this puts it at the arc's
angular midpoint), and for quads the centre node re-placed by the transfinite (Gordon-Hall) rule
x_c = 1/2 sum(mid-edge nodes) - 1/4 sum(vertices), which keeps the element map regular. The
geometry error of the boundary is then O(h^3) instead of O(h^2), so P2/Q2 keep their rates.
Element maps are then quadratic (``MappingIsoparametric``).

Arrays follow skfem: points ``p`` (2, n), cells ``t`` (nloc, nc); the functions here take and give
numpy's (n, 2) / (nc, nloc) where they talk to meshverify.
"""

from __future__ import annotations

from dataclasses import replace
from typing import TYPE_CHECKING

import numpy as np
from skfem import Mesh, MeshQuad1, MeshQuad2, MeshTri1, MeshTri2

from meshverify.errors import SceneError
from meshverify.geometry import Arc, Domain, QuadDomain

if TYPE_CHECKING:
    from meshverify.nodes import NodeSet

__all__ = [
    "ELEMENTS",
    "QUAD_ELEMENTS",
    "mesh_from_nodes",
    "mesh_from_cells",
    "quads_to_triangles",
    "delaunay_triangles",
    "mapped_grid",
    "make_curved",
    "part_facets",
    "vertices",
]

ELEMENTS = ("P1", "P2", "Q1", "Q2")
QUAD_ELEMENTS = ("Q1", "Q2")


def _signed_area(points: np.ndarray, tris: np.ndarray) -> np.ndarray:
    """Signed area of triangles, (nt,): positive for counter-clockwise (a, b, c)."""
    a, b, c = points[tris[:, 0]], points[tris[:, 1]], points[tris[:, 2]]
    return 0.5 * ((b[:, 0] - a[:, 0]) * (c[:, 1] - a[:, 1]) - (b[:, 1] - a[:, 1]) * (c[:, 0] - a[:, 0]))


def _quad_area(points: np.ndarray, quads: np.ndarray) -> np.ndarray:
    """Signed (shoelace) area of quadrilaterals, (nq,)."""
    x, y = points[quads, 0], points[quads, 1]
    return 0.5 * np.sum(x * np.roll(y, -1, axis=1) - np.roll(x, -1, axis=1) * y, axis=1)


def quads_to_triangles(points: np.ndarray, quads: np.ndarray) -> np.ndarray:
    """Split quads (nq, 4, counter-clockwise) into triangles (2 nq, 3) along the shorter diagonal.

    Diagonal 0-2 gives (0, 1, 2), (0, 2, 3); diagonal 1-3 gives (0, 1, 3), (1, 2, 3).
    """
    q = np.asarray(quads)
    d02 = np.linalg.norm(points[q[:, 2]] - points[q[:, 0]], axis=1)
    d13 = np.linalg.norm(points[q[:, 3]] - points[q[:, 1]], axis=1)
    use02 = (d02 <= d13 * (1 + 1e-12))[:, None]
    t1 = np.where(use02, q[:, [0, 1, 2]], q[:, [0, 1, 3]])
    t2 = np.where(use02, q[:, [0, 2, 3]], q[:, [1, 2, 3]])
    return np.vstack([t1, t2])


def delaunay_triangles(points: np.ndarray, domain: Domain) -> np.ndarray:
    """Delaunay triangles (nt, 3, counter-clockwise) of ``points`` (n, 2) inside ``domain``.

    A triangle is kept when its centroid is in the domain and its area exceeds 1e-10 times the
    mean area (collinear boundary nodes give slivers of zero area on the convex hull).
    """
    from scipy.spatial import Delaunay

    tri = Delaunay(points).simplices
    centroid = points[tri].mean(axis=1)
    area = _signed_area(points, tri)
    keep = domain.contains(centroid) & (np.abs(area) > 1e-10 * np.mean(np.abs(area)))
    tri = tri[keep]
    flip = _signed_area(points, tri) < 0
    tri[flip] = tri[flip][:, [0, 2, 1]]
    return tri


def mapped_grid(domain: QuadDomain, n0: int, n1: int) -> tuple[np.ndarray, np.ndarray]:
    """Bilinear-mapped grid of ``n0 x n1`` quads on a ``QuadDomain``: points (n, 2), quads (nc, 4).

    Used by the reference computations that need exact doubling of the element count per side
    (``Domain.structured_grid`` rounds the counts to the spacing).
    """
    S, T = np.meshgrid(np.linspace(0, 1, n0 + 1), np.linspace(0, 1, n1 + 1), indexing="ij")
    x, _ = domain.map(S.ravel(), T.ravel())
    i, j = np.meshgrid(np.arange(n0), np.arange(n1), indexing="ij")
    a = (i * (n1 + 1) + j).ravel()
    return x, np.column_stack([a, a + n1 + 1, a + n1 + 2, a + 1])


def mesh_from_cells(points: np.ndarray, cells: tuple[str, np.ndarray] | None, domain: Domain,
                    element: str) -> tuple[Mesh, list[str]]:
    """Linear skfem mesh (MeshTri1 | MeshQuad1) for ``element`` from points (n, 2) and cells.

    Returns the mesh and notes for the run record (what was built, nodes dropped). Vertices that
    belong to no cell are removed (their unknowns would be singular), so the mesh vertices may be
    a subset of ``points``.
    """
    points = np.asarray(points, float)
    notes: list[str] = []
    kind = None if cells is None else cells[0]
    if element in QUAD_ELEMENTS and kind != "quad":
        source = "random / polygon nodes (Delaunay triangles)" if kind is None else "a triangle mesh file"
        raise SceneError("method.element", element, ["P1", "P2"],
                         f"needs a quadrilateral mesh, and the nodes are {source}")
    if kind == "quad":
        quads = np.array(cells[1], dtype=np.int64)  # a copy: the node set keeps its cells
        flip = _quad_area(points, quads) < 0
        quads[flip] = quads[flip][:, ::-1]
        if element in QUAD_ELEMENTS:
            conn, mesh_cls = quads, MeshQuad1
        else:
            conn, mesh_cls = quads_to_triangles(points, quads), MeshTri1
            notes.append("fem: each quad of the node layout split into 2 triangles (shorter diagonal)")
    elif kind == "triangle":
        conn = np.asarray(cells[1], dtype=np.int64).copy()
        flip = _signed_area(points, conn) < 0
        conn[flip] = conn[flip][:, [0, 2, 1]]
        mesh_cls = MeshTri1
    elif kind is None:
        conn, mesh_cls = delaunay_triangles(points, domain), MeshTri1
        notes.append(f"fem: Delaunay triangulation of {len(points)} nodes, {len(conn)} triangles in the domain")
    else:
        raise SceneError("nodes.file", kind, ["triangle", "quad"], "is a cell type fem cannot use")
    used = np.unique(conn)
    if len(used) < len(points):
        notes.append(f"fem: {len(points) - len(used)} nodes belong to no element and were dropped")
        renumber = np.full(len(points), -1, dtype=np.int64)
        renumber[used] = np.arange(len(used))
        points, conn = points[used], renumber[conn]
    return mesh_cls(points.T.copy(), conn.T.copy()), notes


def mesh_from_nodes(nodes: NodeSet, domain: Domain, element: str) -> tuple[Mesh, list[str]]:
    """The FEM mesh of a run: linear mesh from the node set (rules in the module doc), made
    isoparametric for P2/Q2 when the domain has curved parts. Returns (mesh, notes)."""
    mesh, notes = mesh_from_cells(nodes.points, nodes.cells, domain, element)
    if element in ("P2", "Q2") and any(isinstance(c, Arc) for c in domain.parts.values()):
        mesh, n_moved = make_curved(mesh, domain, nodes.spacing)
        notes.append(f"fem: isoparametric {type(mesh).__name__}, {n_moved} mid-edge nodes moved onto curved parts")
    return mesh, notes


def vertices(mesh: Mesh) -> np.ndarray:
    """Mesh vertices (nv, 2) (for quadratic meshes the first nv doflocs are the vertices)."""
    return mesh.doflocs[:, : mesh.nvertices].T


def part_facets(mesh: Mesh, domain: Domain, part: str, spacing: float | None = None) -> np.ndarray:
    """Indices of the boundary facets of ``mesh`` lying on ``part``.

    A boundary facet is on the part when both end vertices are within tol_v of it and the
    midpoint of the chord within 0.1 x (facet length) + tol_v (the sag of a chord of an arc is
    L^2 / (8 r), well inside that for any sensible mesh; a chord cutting a corner between two
    parts fails it). tol_v = 1e-5 * spacing (spacing defaults to the mean facet length).
    """
    bf = mesh.boundary_facets()
    ends = mesh.doflocs[:, mesh.facets[:, bf]]  # (2, 2 ends, nbf)
    length = np.linalg.norm(ends[:, 1] - ends[:, 0], axis=0)
    h = float(np.mean(length)) if spacing is None else float(spacing)
    tol = 1e-5 * h
    d0 = domain.part_distance(part, ends[:, 0].T)
    d1 = domain.part_distance(part, ends[:, 1].T)
    dm = domain.part_distance(part, 0.5 * (ends[:, 0] + ends[:, 1]).T)
    on = (d0 <= tol) & (d1 <= tol) & (dm <= 0.1 * length + tol)
    return bf[on]


def make_curved(mesh: Mesh, domain: Domain, spacing: float | None = None) -> tuple[Mesh, int]:
    """Quadratic (isoparametric) version of a linear mesh with mid-edge nodes on the arcs.

    MeshTri1 -> MeshTri2, MeshQuad1 -> MeshQuad2 (skfem's ``from_mesh`` places the extra nodes
    at the straight-sided positions first). Returns (mesh, number of mid-edge nodes moved).
    """
    quad = isinstance(mesh, MeshQuad1)
    m2 = (MeshQuad2 if quad else MeshTri2).from_mesh(mesh)
    doflocs = m2.doflocs.copy()
    nv = m2.nvertices
    moved = []
    for name, curve in domain.parts.items():  # loop over the (few) boundary parts only
        if not isinstance(curve, Arc):
            continue
        f = part_facets(mesh, domain, name, spacing)
        mid = nv + f  # skfem numbers the one dof per facet as nvertices + facet index
        c = np.asarray(curve.center, float)[:, None]
        rel = doflocs[:, mid] - c
        doflocs[:, mid] = c + curve.radius * rel / np.linalg.norm(rel, axis=0)
        moved.append(f)
    facets = np.concatenate(moved) if moved else np.zeros(0, dtype=np.int64)
    if quad and len(facets):
        elems = np.unique(m2.f2t[0, facets])
        ed = m2.dofs.element_dofs  # rows 0-3 vertices, 4-7 mid-edge, 8 centre
        doflocs[:, ed[8, elems]] = (0.5 * doflocs[:, ed[4:8, elems]].sum(axis=1)
                                    - 0.25 * doflocs[:, ed[0:4, elems]].sum(axis=1))
    return replace(m2, doflocs=doflocs), int(len(facets))
