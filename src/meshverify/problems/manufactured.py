"""Manufactured solutions given in the scene: any smooth field in x and y, loads derived with sympy.

Poisson (``u`` given)::

    [problem]
    name = "manufactured"
    u = "exp(x)*sin(2*y)"            # -> f = -lap u = 3 exp(x) sin(2 y)

Elasticity (``ux`` and ``uy`` given; the material comes from [material], default E = 1, nu = 0.3,
plane stress)::

    [problem]
    name = "manufactured"
    ux = "exp(x)*sin(2*y)"
    uy = "x**2*y - y**3/3"
    domain = [0.0, 2.0, 0.0, 1.0]    # box [x0, x1, y0, y1] (parts bottom, right, top, left) ...
    # polygon = [[0,0], [2,0], [1,1]] # ... or a simple polygon (parts edge0, edge1, ...)
    dirichlet = ["left", "bottom"]   # parts with u = u_exact; the others get the exact Neumann data

The problem kind follows from the keys: ``u`` selects Poisson, ``ux`` + ``uy`` elasticity (the
class attribute ``kind = "poisson"`` is only the default; ``resolve_kind(params)`` and the instance
attribute ``kind`` give the real one). With sympy (Meurer et al. 2017) the gradient and the load are
derived exactly: f = -(u_xx + u_yy) for Poisson; for elasticity eps = sym(grad u),
sigma = lam tr(eps) I + 2 mu eps with the material's (effective 2D) lam and mu, b = -div sigma.
Neumann data are the exact flux grad u . n or traction sigma n. Everything is compiled with
``sympy.lambdify`` to vectorised numpy (constants broadcast to shape (n,)). This is the method of
manufactured solutions (Roache 2002; Salari & Knupp 2000).

Expressions may use x, y, the constants pi and E (Euler's number), numbers, + - * / ** ^ and the
functions listed in ``FUNCTIONS``; anything else raises a SceneError that names the key
(``problem.u``, ``problem.ux``, ``problem.uy``), the value and what is allowed. With
``dirichlet = []`` the problem is free floating (pure Neumann: defined up to a constant or a rigid
motion) and ``meshverify run`` refuses it.
"""

from __future__ import annotations

import io
import keyword
import tokenize
from collections.abc import Callable
from typing import Any, ClassVar

import numpy as np
import shapely
import sympy
from sympy.parsing.sympy_parser import convert_xor, parse_expr, standard_transformations

from ..errors import SceneError
from ..geometry import Domain, PolygonDomain, QuadDomain
from ..material import Material
from ..problem import Problem, register_problem
from ..schema import Option

__all__ = ["Manufactured", "FUNCTIONS", "parse_expression"]

X, Y = sympy.symbols("x y", real=True)

#: functions an expression may call
FUNCTIONS: dict[str, Any] = {
    "exp": sympy.exp, "log": sympy.log, "sqrt": sympy.sqrt,
    "sin": sympy.sin, "cos": sympy.cos, "tan": sympy.tan, "cot": sympy.cot,
    "asin": sympy.asin, "acos": sympy.acos, "atan": sympy.atan, "atan2": sympy.atan2,
    "sinh": sympy.sinh, "cosh": sympy.cosh, "tanh": sympy.tanh,
    "asinh": sympy.asinh, "acosh": sympy.acosh, "atanh": sympy.atanh,
    "Abs": sympy.Abs, "abs": sympy.Abs, "sign": sympy.sign,
}
_NAMES: dict[str, Any] = {"x": X, "y": Y, "pi": sympy.pi, "E": sympy.E, **FUNCTIONS}
_OPERATORS = {"+", "-", "*", "/", "**", "^", "(", ")", ","}
_ALLOWED = "a sympy expression in x and y"
_HELP = ("use x, y, numbers, pi, E, + - * / ** and the functions " + ", ".join(sorted(FUNCTIONS)))
_DEFAULT_BOX = [0.0, 1.0, 0.0, 1.0]


def parse_expression(key: str, value: Any) -> sympy.Expr:
    """Parse one scene expression into a real sympy expression in x and y, or raise SceneError."""
    if isinstance(value, int | float) and not isinstance(value, bool):
        value = repr(value)
    if not isinstance(value, str):
        raise SceneError(key, value, _ALLOWED, "is not a string")
    if not value.strip():
        raise SceneError(key, value, _ALLOWED, "is empty")

    def bad(reason: str) -> SceneError:
        return SceneError(key, value, _ALLOWED, f"{reason}; {_HELP}")

    # token check first: only known names and arithmetic, so nothing else is ever evaluated
    try:
        tokens = list(tokenize.generate_tokens(io.StringIO(value.strip()).readline))
    except (tokenize.TokenError, SyntaxError, IndentationError) as exc:
        raise bad(f"is not a valid expression ({exc.args[0] if exc.args else exc})") from None
    unknown, odd = [], []
    for tok in tokens:
        if tok.type == tokenize.NAME:
            if keyword.iskeyword(tok.string) or tok.string not in _NAMES:
                unknown.append(tok.string)
        elif tok.type == tokenize.OP:
            if tok.string not in _OPERATORS:
                odd.append(f"the operator {tok.string!r}")
        elif tok.type not in (tokenize.NUMBER, tokenize.NEWLINE, tokenize.NL, tokenize.ENDMARKER):
            odd.append(f"the unexpected token {tok.string!r}")
    if unknown:
        raise bad(f"uses unknown name(s) {', '.join(dict.fromkeys(unknown))}")
    if odd:
        raise bad(f"uses {odd[0]}")
    if len(value) > MAX_EXPRESSION_LENGTH:
        raise bad(f"is {len(value)} characters long (at most {MAX_EXPRESSION_LENGTH})")
    long_numbers = [t.string for t in tokens if t.type == tokenize.NUMBER and len(t.string) > MAX_DIGITS]
    if long_numbers:
        raise bad(f"has a number of {len(long_numbers[0])} digits (at most {MAX_DIGITS})")
    _check_number_sizes(value.strip(), bad)
    try:
        expr = parse_expr(
            value.strip(), local_dict=dict(_NAMES),
            global_dict={"__builtins__": {}, "Integer": sympy.Integer, "Float": sympy.Float,
                         "Rational": sympy.Rational, "Symbol": sympy.Symbol},
            transformations=standard_transformations + (convert_xor,),
        )
    except Exception as exc:  # noqa: BLE001 - any parse failure is a bad scene value
        raise bad(f"is not a valid expression ({type(exc).__name__}: {exc})") from None
    if not isinstance(expr, sympy.Expr):
        raise bad(f"is not a scalar expression (it parses as {type(expr).__name__})")
    if expr.has(sympy.I, sympy.zoo, sympy.oo, -sympy.oo, sympy.nan):
        raise bad("is not a finite real expression")
    if not expr.free_symbols <= {X, Y}:  # cannot happen after the token check; kept as a guard
        raise bad(f"uses unknown symbol(s) {sorted(map(str, expr.free_symbols - {X, Y}))}")
    return expr


#: bounds checked before sympy evaluates anything (an exponent tower such as 9**9**9 is an integer
#: of 370 million digits that sympy would compute)
MAX_EXPRESSION_LENGTH, MAX_DIGITS, MAX_MAGNITUDE = 2000, 30, 300.0


def _check_number_sizes(text: str, bad) -> None:
    """Refuse a power of numbers whose value has more than MAX_MAGNITUDE decimal digits, checked
    bottom-up on the unevaluated tree, so no large power is ever evaluated."""
    try:
        tree = parse_expr(text, local_dict=dict(_NAMES), evaluate=False,
                          global_dict={"__builtins__": {}, "Integer": sympy.Integer, "Float": sympy.Float,
                                       "Rational": sympy.Rational, "Symbol": sympy.Symbol,
                                       "Add": sympy.Add, "Mul": sympy.Mul, "Pow": sympy.Pow},
                          transformations=standard_transformations + (convert_xor,))
    except Exception:  # noqa: BLE001 - the full parse below reports it
        return
    if not isinstance(tree, sympy.Basic):
        return

    def visit(node: sympy.Basic) -> None:
        for arg in node.args:
            visit(arg)
        if isinstance(node, sympy.Pow) and node.base.is_number and node.exp.is_number:
            try:
                b, e = abs(complex(node.base)), abs(complex(node.exp))
            except (TypeError, ValueError, OverflowError):
                raise bad("has a power too large to evaluate") from None
            if b not in (0.0, 1.0) and e * abs(np.log10(b)) > MAX_MAGNITUDE:
                raise bad(f"has a power of about 10^{e * np.log10(b):.3g} (numbers up to 10^{MAX_MAGNITUDE:g})")

    visit(tree)


def _compile(expr: sympy.Expr) -> Callable[[np.ndarray], np.ndarray]:
    """numpy function of points (n, 2) -> (n,), constants broadcast."""
    fn = sympy.lambdify((X, Y), expr, modules="numpy")

    def f(x: np.ndarray) -> np.ndarray:
        x = np.asarray(x, float)
        v = np.asarray(fn(x[:, 0], x[:, 1]), dtype=float)
        return np.broadcast_to(v, (len(x),)).copy()

    return f


@register_problem
class Manufactured(Problem):
    name = "manufactured"
    description = "Your own exact solution (sympy expressions u, or ux and uy); loads derived symbolically"
    kind = "poisson"  # default only: resolve_kind(params) / the instance attribute give the real kind
    analyses = frozenset({"static"})
    #: the parameters below, as typed attributes (set by Problem.__init__)
    u: str | None
    ux: str | None
    uy: str | None
    polygon: Any
    dirichlet: list[str] | None

    parameters: ClassVar[dict[str, Option]] = {
        "u": Option("str", None, "exact solution of a Poisson problem, a sympy expression in x and y"),
        "ux": Option("str", None, "exact x displacement (elasticity), a sympy expression in x and y"),
        "uy": Option("str", None, "exact y displacement (elasticity), a sympy expression in x and y"),
        "domain": Option("list[float]", list(_DEFAULT_BOX), "box [x0, x1, y0, y1]"),
        "polygon": Option("any", None, "simple polygon [[x, y], ...] (at least 3 vertices), "
                                       "instead of domain; parts edge0, edge1, ..."),
        "dirichlet": Option("list[str]", None, "parts with Dirichlet data (default: all); "
                                               "the others get the exact Neumann data"),
    }
    default_material: ClassVar[dict] = {"E": 1.0, "nu": 0.3, "plane": "stress"}

    @classmethod
    def resolve_kind(cls, params: dict[str, Any]) -> str:
        u, ux, uy = params.get("u"), params.get("ux"), params.get("uy")
        if u is not None:
            if ux is not None or uy is not None:
                raise SceneError("problem.u", u, "either problem.u (Poisson) or problem.ux and problem.uy "
                                 "(elasticity)", "cannot be combined with problem.ux / problem.uy")
            return "poisson"
        if ux is None and uy is None:
            raise SceneError("problem.u", SceneError.MISSING,  # type: ignore[attr-defined]
                             "problem.u (Poisson) or problem.ux and problem.uy (elasticity)",
                             "is required: the manufactured problem needs its exact solution")
        if uy is None:
            raise SceneError("problem.uy", SceneError.MISSING, _ALLOWED,  # type: ignore[attr-defined]
                             "is required together with problem.ux")
        if ux is None:
            raise SceneError("problem.ux", SceneError.MISSING, _ALLOWED,  # type: ignore[attr-defined]
                             "is required together with problem.uy")
        return "elasticity"

    def __init__(self, params: dict[str, Any], material: Material | None):
        full = {k: opt.default for k, opt in self.parameters.items()}
        full.update(params)
        self.kind = self.resolve_kind(full)
        keys = ("u",) if self.kind == "poisson" else ("ux", "uy")
        exprs = [parse_expression(f"problem.{k}", full[k]) for k in keys]
        if self.kind == "elasticity" and material is None:
            material = Material(**self.default_material)
        super().__init__(full, material)  # builds (and checks) the domain
        self._dirichlet_parts = self._check_dirichlet(full.get("dirichlet"))
        self.free_floating = not self._dirichlet_parts
        self._derive(exprs)
        self._check_finite(keys, [full[k] for k in keys])

    # ---- domain and boundary ---------------------------------------------------------------
    def build_domain(self) -> Domain:
        poly, box = self.params.get("polygon"), self.params.get("domain")
        if poly is not None:
            if box is not None and list(box) != _DEFAULT_BOX:
                raise SceneError("problem.polygon", poly, "either problem.domain or problem.polygon",
                                 "cannot be combined with problem.domain")
            return self._polygon(poly)
        box = _DEFAULT_BOX if box is None else box
        ok = isinstance(box, list | tuple) and len(box) == 4
        if ok:
            try:
                x0, x1, y0, y1 = (float(v) for v in box)
            except (TypeError, ValueError):
                ok = False
        if not ok or not (np.isfinite([x0, x1, y0, y1]).all() and x0 < x1 and y0 < y1):
            raise SceneError("problem.domain", box, "[x0, x1, y0, y1] with x0 < x1 and y0 < y1",
                             "is not a box")
        return QuadDomain.box(x0, x1, y0, y1)

    @staticmethod
    def _polygon(poly: Any) -> PolygonDomain:
        allowed = "a list of at least 3 [x, y] vertices of a simple polygon"
        try:
            v = np.array(poly, dtype=float)
        except (TypeError, ValueError):
            raise SceneError("problem.polygon", poly, allowed, "is not a list of [x, y] pairs") from None
        if v.ndim != 2 or v.shape[1] != 2:
            raise SceneError("problem.polygon", poly, allowed, "is not a list of [x, y] pairs")
        if len(v) < 3:
            raise SceneError("problem.polygon", poly, allowed, f"has only {len(v)} vertices")
        if not np.isfinite(v).all():
            raise SceneError("problem.polygon", poly, allowed, "has non-finite coordinates")
        shape = shapely.Polygon(v)
        if not shape.is_valid or shape.area <= 0.0:
            raise SceneError("problem.polygon", poly, allowed, "is self-intersecting or has no area")
        return PolygonDomain(v)

    def _check_dirichlet(self, parts: Any) -> list[str]:
        names = list(self.domain.parts)
        if parts is None:
            return names
        if isinstance(parts, str):
            parts = [parts]
        for p in parts:
            if p not in names:
                raise SceneError("problem.dirichlet", p, names, "is not a boundary part of the domain")
        return [n for n in names if n in parts]

    def boundary_conditions(self):
        return [self.exact_dirichlet(p) if p in self._dirichlet_parts else self.exact_neumann(p)
                for p in self.domain.parts]

    # ---- symbolic derivation ---------------------------------------------------------------
    def _derive(self, exprs: list[sympy.Expr]) -> None:
        grads = [[sympy.diff(e, X), sympy.diff(e, Y)] for e in exprs]
        if self.kind == "poisson":
            loads = [-(sympy.diff(grads[0][0], X) + sympy.diff(grads[0][1], Y))]
        else:
            lam, mu = sympy.Float(self.material.lam), sympy.Float(self.material.mu)
            eps = [[(grads[i][j] + grads[j][i]) / 2 for j in range(2)] for i in range(2)]
            tr = eps[0][0] + eps[1][1]
            sig = [[lam * tr * int(i == j) + 2 * mu * eps[i][j] for j in range(2)] for i in range(2)]
            loads = [-(sympy.diff(sig[i][0], X) + sympy.diff(sig[i][1], Y)) for i in range(2)]
        #: the symbolic fields, for reports: {"u": [...], "grad": [[...]], "load": [...]}
        self.symbolic = {"u": exprs, "grad": grads, "load": loads}
        self._u = [_compile(e) for e in exprs]
        self._grad = [[_compile(g) for g in row] for row in grads]
        self._load = [_compile(b) for b in loads]

    def _check_finite(self, keys, values) -> None:
        """The value finite at interior quadrature points, on grids of nodes and along the boundary
        (where nodes and Dirichlet data sit: log(x) on x = 0, 1/(x - 0.5) on a grid line); gradient
        and load at the interior quadrature points (a corner singularity such as r^(2/3), whose
        gradient is infinite at the corner only, stays allowed). A singular expression is an input
        error, not a failed solve."""
        d = self.domain
        e = d.min_extent
        inner = d.quadrature(e / 2)[0]
        everywhere = np.vstack([inner, *(d.structured_points(e / n) for n in (8, 10, 16)), d.boundary_points(e / 16)])
        with np.errstate(all="ignore"):
            for i, (k, v) in enumerate(zip(keys, values, strict=True)):
                for what, f, pts in (("value", self._u[i], everywhere), ("gradient", self._grad[i][0], inner),
                                     ("gradient", self._grad[i][1], inner), ("load", self._load[i], inner)):
                    vals = f(pts)
                    bad = ~np.isfinite(vals)
                    if bad.any():
                        p = pts[np.argmax(bad)]
                        raise SceneError(f"problem.{k}", v, f"{_ALLOWED}, smooth on the domain",
                                         f"has a non-finite {what} on the domain, "
                                         f"e.g. at ({p[0]:.4g}, {p[1]:.4g})")

    # ---- fields ----------------------------------------------------------------------------
    def exact_u(self, x: np.ndarray) -> np.ndarray:
        return np.column_stack([f(x) for f in self._u])

    def exact_grad(self, x: np.ndarray) -> np.ndarray:
        return np.stack([np.column_stack([f(x) for f in row]) for row in self._grad], axis=1)

    def body_force(self, x: np.ndarray) -> np.ndarray:
        return np.column_stack([f(x) for f in self._load])
