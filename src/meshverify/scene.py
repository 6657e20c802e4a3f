"""Scene files: TOML -> frozen, validated Scene.

A scene is problem + material + nodes + method + effects + outputs (format in DESIGN.md). Every
error names the key, the bad value and what is allowed, and is raised before anything is
computed.
"""

from __future__ import annotations

import hashlib
import json
import tomllib
from dataclasses import dataclass
from pathlib import Path
from types import MappingProxyType
from typing import Any

import numpy as np

from .effects import validate_effects
from .errors import MeshverifyError, SceneError
from .material import Material
from .methods import get_method
from .nodes import NODE_KINDS
from .problems import get_problem_class, make_problem
from .schema import REQUIRED, Option, check_unknown_keys, validate_table

__all__ = ["Scene", "load_scene", "scene_from_dict", "FIELDS", "NORMS"]

TOP_KEYS = ("name", "problem", "material", "nodes", "method", "effects", "outputs")
FIELDS = ("u", "exact", "error", "grad", "strain", "stress", "velocity", "density", "damage", "dilatation")
NORMS = ("l2", "h1", "energy", "max_abs", "nodal")


def _freeze(d: dict[str, Any]) -> MappingProxyType:
    return MappingProxyType({k: (tuple(v) if isinstance(v, list) else v) for k, v in d.items()})


def _plain(v: Any) -> Any:
    if isinstance(v, MappingProxyType | dict):
        return {k: _plain(x) for k, x in v.items()}
    if isinstance(v, tuple | list):
        return [_plain(x) for x in v]
    return v


@dataclass(frozen=True)
class ProblemSpec:
    name: str
    params: MappingProxyType


@dataclass(frozen=True)
class NodeSpec:
    kind: str
    spacing: float
    jitter: float = 0.0
    seed: int = 0
    file: str | None = None

    def to_dict(self) -> dict[str, Any]:
        """Only the keys that this kind of node set takes (so the dict validates again)."""
        keys = {"grid": ("kind", "spacing"), "perturbed": ("kind", "spacing", "jitter", "seed"),
                "random": ("kind", "spacing", "seed"), "file": ("kind", "spacing", "file")}[self.kind]
        return {k: getattr(self, k) for k in keys}


@dataclass(frozen=True)
class MethodSpec:
    name: str
    options: MappingProxyType


@dataclass(frozen=True)
class OutputSpec:
    fields: tuple[str, ...]
    norms: tuple[str, ...]
    frames: int = 0
    vtu: bool = True


@dataclass(frozen=True)
class Scene:
    """A validated scene; ``to_dict()`` is its canonical JSON form and ``key()`` a hash of it."""

    name: str
    problem: ProblemSpec
    material: Material | None
    nodes: NodeSpec
    method: MethodSpec
    effects: MappingProxyType
    outputs: OutputSpec
    source: str | None = None

    def to_dict(self) -> dict[str, Any]:
        d: dict[str, Any] = {
            "name": self.name,
            "problem": {"name": self.problem.name,
                        **{k: v for k, v in _plain(self.problem.params).items() if v is not None}},
            "nodes": self.nodes.to_dict(),
            "method": {"name": self.method.name, **_plain(self.method.options)},
            "effects": _plain(self.effects),
            "outputs": _plain(vars(self.outputs)),
        }
        if self.material is not None:
            d["material"] = self.material.to_dict()
        return d

    def key(self) -> str:
        """sha256 of the canonical JSON (sorted keys) of the scene."""
        blob = json.dumps(self.to_dict(), sort_keys=True, default=str).encode()
        return hashlib.sha256(blob).hexdigest()

    def build_problem(self):
        """The problem instance of this scene."""
        return make_problem(self.problem.name, dict(self.problem.params), self.material)


def read_toml(path: str | Path, what: str) -> dict[str, Any]:
    """Parse a TOML file; a missing file or a syntax error is one clear message naming ``what``."""
    path = Path(path)
    if not path.is_file():
        raise MeshverifyError(f"{what} file {str(path)!r} does not exist")
    try:
        return tomllib.loads(path.read_text())
    except tomllib.TOMLDecodeError as exc:
        raise MeshverifyError(f"{what} file {str(path)!r} is not valid TOML: {exc}") from None


def load_scene(path: str | Path) -> Scene:
    """Read and validate a TOML scene file."""
    path = Path(path)
    data = read_toml(path, "scene")
    data.setdefault("name", path.stem)
    return scene_from_dict(data, source=str(path))


def _table(data: dict[str, Any], key: str, required: bool) -> dict[str, Any]:
    if key not in data:
        if required:
            raise SceneError(f"[{key}]", SceneError.MISSING, f"a [{key}] table", "is required")  # type: ignore[attr-defined]
        return {}
    value = data[key]
    if not isinstance(value, dict):
        raise SceneError(key, value, "a table", "is not a table")
    return dict(value)


def _name(table: dict[str, Any], prefix: str) -> str:
    if "name" not in table:
        raise SceneError(f"{prefix}.name", SceneError.MISSING, "a string", "is required")  # type: ignore[attr-defined]
    name = table.pop("name")
    if not isinstance(name, str):
        raise SceneError(f"{prefix}.name", name, "a string", "is not a string")
    return name


MATERIAL_KEYS = {
    "E": Option("float", doc="Young's modulus", low=0.0),
    "nu": Option("float", doc="Poisson's ratio", low=-1.0, high=0.5),
    "plane": Option("str", doc="2D idealisation", choices=("stress", "strain")),
    "rho": Option("float", doc="mass density", low=0.0),
    "thickness": Option("float", doc="out-of-plane thickness", low=0.0),
}


def _material(table: dict[str, Any], kind: str, problem_name: str, defaults: dict[str, Any]) -> Material | None:
    if kind == "poisson":
        if table:
            raise SceneError("material", table, "no [material] table",
                             f"is not used: problem {problem_name!r} is a scalar Poisson problem")
        return None
    base = {**Material().to_dict(), **defaults}
    schema = {k: Option(**{**vars(o), "default": base[k]}) for k, o in MATERIAL_KEYS.items()}
    return Material(**validate_table(table, schema, "material."))


def _nodes(table: dict[str, Any], domain) -> NodeSpec:
    kind = table.get("kind", "grid")
    if kind not in NODE_KINDS:
        raise SceneError("nodes.kind", kind, NODE_KINDS)
    extent = domain.min_extent
    schema: dict[str, Option] = {
        "kind": Option("str", "grid", choices=NODE_KINDS),
        "spacing": Option(
            "float", None if kind == "file" else REQUIRED, "nominal nodal spacing h", low=0.0,
            check=lambda v: None if v <= extent else
            f"(0, {extent:g}]: the spacing must not exceed the domain's smallest extent {extent:g}",
        ),
    }
    if kind == "perturbed":
        schema["jitter"] = Option("float", 0.3, "fraction of the spacing", low=0.0, low_inclusive=True, high=0.5)
    if kind in ("perturbed", "random"):
        schema["seed"] = Option("int", 0, "random seed")
    if kind == "file":
        schema["file"] = Option("str", doc="mesh file read with meshio (its points are the nodes)")
    values = validate_table(table, schema, "nodes.")
    if kind == "file":
        from .nodes import _read_mesh_file

        points, _ = _read_mesh_file(values["file"])
        if values["spacing"] is None:
            from scipy.spatial import cKDTree

            d, _ = cKDTree(points).query(points, k=2)
            values["spacing"] = float(np.median(d[:, 1])) if len(points) > 1 else extent
    return NodeSpec(**values)


def scene_from_dict(data: dict[str, Any], source: str | None = None) -> Scene:
    """Validate a scene given as a dict (the parsed TOML)."""
    if not isinstance(data, dict):
        raise SceneError("scene", data, "a table", "is not a table")
    check_unknown_keys(data, TOP_KEYS, "")
    name = data.get("name", "scene")
    if not isinstance(name, str):
        raise SceneError("name", name, "a string", "is not a string")

    problem_table = _table(data, "problem", True)
    problem_name = _name(problem_table, "problem")
    cls = get_problem_class(problem_name)
    params = validate_table(problem_table, cls.parameters, "problem.")
    kind = cls.resolve_kind(params)

    material = _material(_table(data, "material", False), kind, problem_name, cls.default_material)
    problem = make_problem(problem_name, params, material)  # builds the domain; checks parameters

    method_table = _table(data, "method", True)
    method = get_method(_name(method_table, "method"))
    if kind not in method.kinds:
        raise SceneError("method.name", method.name, f"a method for {kind} problems",
                         f"does not solve {kind} problems")
    options = validate_table(method_table, method.options, "method.")

    nodes = _nodes(_table(data, "nodes", True), problem.domain)
    effects = validate_effects(_table(data, "effects", False), method)

    out_schema = {
        "fields": Option("list[str]", ["u"], "fields written to fields.vtu", choices=FIELDS),
        "norms": Option("list[str]", ["l2", "h1", "energy", "max_abs"], "error norms", choices=NORMS),
        "frames": Option("int", 0, "frames of a dynamic run written as XDMF", low=0, low_inclusive=True),
        "vtu": Option("bool", True, "write fields.vtu"),
    }
    outputs = validate_table(_table(data, "outputs", False), out_schema, "outputs.")

    return Scene(
        name=name,
        problem=ProblemSpec(problem_name, _freeze(params)),
        material=material,
        nodes=nodes,
        method=MethodSpec(method.name, _freeze(options)),
        effects=MappingProxyType({k: _freeze(v) for k, v in effects.items()}),
        outputs=OutputSpec(
            fields=tuple(outputs["fields"]), norms=tuple(outputs["norms"]),
            frames=outputs["frames"], vtu=outputs["vtu"],
        ),
        source=source,
    )
