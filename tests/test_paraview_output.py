"""ParaView-ready output (issue 16, item 4): symmetric tensors with six components, the exact and
error stress, P2/Q2 written as quadratic cells, and a .pvd index of a study's runs."""

from __future__ import annotations

import xml.etree.ElementTree as ET

import meshio
import numpy as np
import pytest

from meshverify.loader import scene_from_dict
from meshverify.run import TENSOR_ORDER, run_scene


def _run(tmp_path, element: str, plane: str = "stress", problem: str = "timoshenko_beam", spacing: float = 3.0):
    scene = scene_from_dict({"problem": {"name": problem}, "method": {"name": "fem", "element": element},
                             "material": {"E": 3.0e7, "nu": 0.3, "plane": plane},
                             "nodes": {"spacing": spacing},
                             "outputs": {"fields": ["u", "stress", "strain", "exact", "error"]}})
    assert run_scene(scene, tmp_path)["status"] == "ok"
    return meshio.read(tmp_path / "fields.vtu")


@pytest.mark.parametrize(("element", "cell", "corners"), [("P2", "triangle6", 3), ("Q2", "quad9", 4)])
def test_quadratic_elements_are_written_as_quadratic_cells_in_vtk_order(tmp_path, element, cell, corners):
    mesh = _run(tmp_path, element)
    (block,) = mesh.cells
    assert block.type == cell
    p, c = mesh.points[:, :2], block.data
    # VTK order: the corners, then the midpoint of edge (k, k+1) as node corners + k, then (Q2) the centre
    for k in range(corners):
        mid = 0.5 * (p[c[:, k]] + p[c[:, (k + 1) % corners]])
        assert np.abs(p[c[:, corners + k]] - mid).max() < 1e-12
    if cell == "quad9":
        assert np.abs(p[c[:, 8]] - p[c[:, :4]].mean(axis=1)).max() < 1e-12
    assert len(mesh.points) > len(np.unique(c[:, :corners]))  # the mid-edge nodes are written


def test_stress_and_strain_are_six_component_tensors_with_their_exact_values(tmp_path):
    """On the linear patch FEM P1 is exact: stress_error vanishes to round-off, the tensors have six
    components in ParaView's order, and sigma_zz follows the plane (nu (sxx + syy) in plane strain)."""
    assert TENSOR_ORDER == ("xx", "yy", "zz", "xy", "yz", "xz")
    for plane in ("stress", "strain"):
        mesh = _run(tmp_path / plane, "P1", plane, problem="patch_linear", spacing=0.25)
        s, e = mesh.point_data["stress"], mesh.point_data["strain"]
        assert s.shape[1] == 6 and e.shape[1] == 6
        assert np.abs(mesh.point_data["stress_error"]).max() < 1e-8 * np.abs(mesh.point_data["stress_exact"]).max()
        expected_zz = 0.3 * (s[:, 0] + s[:, 1]) if plane == "strain" else 0.0 * s[:, 0]
        assert np.allclose(s[:, 2], expected_zz, atol=1e-9 * np.abs(s).max())
        expected_ezz = -0.3 / 0.7 * (e[:, 0] + e[:, 1]) if plane == "stress" else 0.0 * e[:, 0]
        assert np.allclose(e[:, 2], expected_ezz, atol=1e-12)
        assert np.all(s[:, 4:] == 0) and np.all(e[:, 4:] == 0)


def test_particle_stress_is_a_tensor_too(tmp_path):
    scene = scene_from_dict({"problem": {"name": "plate_tension"}, "method": {"name": "pd", "model": "lps"},
                             "nodes": {"spacing": 0.1}, "outputs": {"fields": ["u", "stress"]}})
    assert run_scene(scene, tmp_path)["status"] == "ok"
    s = meshio.read(tmp_path / "fields.vtu").point_data["stress"]
    assert s.shape[1] == 6 and np.abs(s[:, 0]).max() > 0


def test_a_study_writes_a_paraview_collection_of_its_runs(tmp_path):
    from meshverify.studies import run_study, study_from_dict

    study = study_from_dict({"name": "c", "base": {"problem": {"name": "poisson_sine"}, "nodes": {"spacing": 0.25}},
                             "sweep": {"methods": [{"name": "fem"}], "product": {"nodes.spacing": [0.25, 0.125]}}})
    run_study(study, tmp_path, progress=False)
    sets = ET.parse(tmp_path / "runs.pvd").findall(".//DataSet")
    assert [d.get("timestep") for d in sets] == ["0", "1"]
    assert all((tmp_path / d.get("file")).is_file() for d in sets)
    assert sets[1].get("name") == "fem-P1 nodes.spacing=0.125"
