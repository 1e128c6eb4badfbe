"""Generate the numeric model code from the symbolic equations of motion.

The generated modules (``twipkit/model/generated/torque.py`` and ``voltage.py``) are plain
arithmetic on floats or NumPy arrays -- ``sin``/``cos`` from NumPy, no sympy at run time -- so
they broadcast over a batch axis and compile unchanged with numba. They are committed; a test
regenerates them and checks that the result is identical, so they cannot drift from
:mod:`twipkit.model.symbolic`. Regenerate with ``python -m twipkit.model.codegen``.

Each module defines, for the inputs of its kind (wheel torques in N m, or motor voltages in V):

``accelerations(psi, phi, v, psi_dot, phi_dot, u_l, u_r, f_b, f_l, f_r, *p)``
    (v', psi_dot', phi_dot') from ``M(q) u' = F``.
``jacobian(...)``
    Same arguments; the 3x5 derivatives of the accelerations with respect to
    (psi, phi, v, psi_dot, phi_dot), then 3x2 with respect to the inputs, then 3x3 with respect
    to the disturbances, row-major: 30 values, exact (``M^-1 (dF/dz - dM/dz u')``).
``mass_matrix(phi, *p)``, ``energy(X, psi, phi, v, psi_dot, phi_dot, *p)``,
``motor_current(v, psi_dot, phi_dot, u_l, u_r, *p)``,
``wheel_torque(v, psi_dot, phi_dot, u_l, u_r, *p)`` (the motor law: N_g K_t i, or the torques)
``torque_constants(*p)``, ``wheel_torque_at(v, psi_dot, phi_dot, u_l, u_r, C, b, i, w)``
    The motor law split as the accelerations below are (constants hoisted, read from a
    block array): what a compiled loop calls.
``sector(phi, v, psi_dot, phi_dot, *p)`` / ``sector_at_zero(v, psi_dot, phi_dot, *p)``
    Muhammad et al. (2013)'s multiple-operating-point (sector) model, see :func:`sector_columns`.

and, for compiled loops, the accelerations split into a per-robot and a per-step part
(:func:`_emit_split`): every subexpression of the parameters alone is computed once by

``constants_sloped(*p)`` / ``constants_level(*p)``
    The tuple named by ``CONSTANTS_SLOPED`` / ``CONSTANTS_LEVEL`` (parameters used as they
    are, then the hoisted ``k0, k1, ...``); ``level`` substitutes ``alpha = 0`` symbolically,
    which removes every ``sin``/``cos`` of the slope and of the heading ``psi``.
``accelerations_sloped(s_psi, c_psi, s_phi, c_phi, v, psi_dot, phi_dot, *inputs, *forces, *c)``
``accelerations_level(s_phi, c_phi, v, psi_dot, phi_dot, *inputs, *forces, *c)``
    The same accelerations as ``accelerations``, from those constants and the sines and
    cosines of the angles (the caller computes them: a compiled loop shares them with
    ``X' = v cos psi, Y' = v sin psi`` and may use its own vectorisable sin/cos). No
    ``sin``/``cos`` call inside.
``accelerations_sloped_at(..., C, b, i, w)`` / ``accelerations_level_at(..., C, b, i, w)``
    The same with the constants read from a 2-D array, constant ``j`` at ``C[b, i + j*w]``
    (robots in structure-of-arrays blocks of width ``w``).
"""

from __future__ import annotations

import hashlib
import inspect
import sys
from pathlib import Path

import sympy as sm
from sympy.printing.numpy import NumPyPrinter

from twipkit.model import symbolic

GENERATED_DIR = Path(__file__).with_name("generated")
KINDS = ("torque", "voltage")

_STATE_ARGS = ("psi", "phi", "v", "psi_dot", "phi_dot")


class _Printer(NumPyPrinter):
    """Prints ``sin(x)`` rather than ``numpy.sin(x)`` (names imported at the module top)."""

    def __init__(self) -> None:
        super().__init__({"fully_qualified_modules": False, "inline": True})

    def _print_Pow(self, expr, rational=False):  # small integer powers as products: faster
        base, exp = expr.as_base_exp()
        if exp.is_Integer and 2 <= int(exp) <= 4:
            b = self.parenthesize(base, 100)
            # parenthesised: the Mul printer may place this after a "/"
            return "(" + "*".join([b] * int(exp)) + ")"
        if exp == -1:
            return f"1.0/{self.parenthesize(base, 100)}"
        return super()._print_Pow(expr, rational=rational)


def _solve3(M: sm.Matrix, rhs: sm.Matrix) -> sm.Matrix:
    """Closed-form solution of M y = rhs for a 3x3 M, exploiting its structural zeros."""
    m = sm.Matrix(3, 3, lambda i, j: sm.Symbol(f"m{min(i, j)}{max(i, j)}"))
    zeros = {m[i, j]: 0 for i in range(3) for j in range(3) if M[i, j] == 0}
    m = m.xreplace(zeros)
    r = sm.Matrix(sm.symbols("r0:3"))
    sol = (m.adjugate() * r) / m.det()
    sol = sol.applyfunc(sm.factor)
    back = {sm.Symbol(f"m{i}{j}"): M[i, j] for i in range(3) for j in range(i, 3)}
    back.update({r[i]: rhs[i] for i in range(3)})
    return sol.xreplace(back)


def _variant(model: symbolic.SymbolicModel, kind: str):
    """Forcing and input symbols for wheel-torque or motor-voltage inputs."""
    p = dict(zip(("g", "m_B", "d", "I_p", "I_y", "I_r", "m_W", "R", "L", "J_s", "J_d",
                  "N_g", "J_r", "K_t", "K_e", "R_a", "c_bw", "c_wg", "alpha"), model.params))
    u_l, u_r = sm.symbols("u_l u_r", real=True)
    psi, phi = model.q[1], model.q[2]
    v, w, pd = model.u
    rel_l = (v - p["L"] * w) / p["R"] - pd
    rel_r = (v + p["L"] * w) / p["R"] - pd
    if kind == "torque":
        tau = {model.inputs[0]: u_l, model.inputs[1]: u_r}
        current = (sm.Integer(0), sm.Integer(0))
    else:
        i_l = (u_l - p["K_e"] * p["N_g"] * rel_l) / p["R_a"]
        i_r = (u_r - p["K_e"] * p["N_g"] * rel_r) / p["R_a"]
        tau = {model.inputs[0]: p["N_g"] * p["K_t"] * i_l,
               model.inputs[1]: p["N_g"] * p["K_t"] * i_r}
        current = (i_l, i_r)
    F = model.forcing.xreplace(tau)
    torque = (tau[model.inputs[0]], tau[model.inputs[1]])
    return F, (u_l, u_r), current, torque, (psi, phi, v, w, pd)


def sector_columns(model: symbolic.SymbolicModel, F: sm.Matrix, z: tuple, inputs: tuple,
                   at_zero: bool):
    """Forcing columns of Muhammad et al. (2013)'s sector model.

    Muhammad et al. 2013 (eq. 10-11, published-values.md) writes each nonlinear term as a
    coefficient frozen at the operating point times one state: the gravity terms g(phi) as
    ``(g(phi_i)/phi_i) * phi``; a product of speeds ``c(phi) s_a s_b`` as ``(c(phi_i) s_a,i) *
    s_b``, keeping ``phi_dot`` as the variable when it appears (otherwise the later speed in state
    order); at ``phi_i = 0``, where ``c(0) = 0``, the product goes to the ``phi`` column as ``c'(0)
    s_a,i s_b,i * phi`` (the paper's model 2). Terms linear in a speed (friction, back-EMF) keep
    their coefficient at ``phi_i``.

    Returns the 3x6 forcing columns (state order x, v, psi, psi_dot, phi, phi_dot) as
    expressions of ``phi`` (absent when ``at_zero``) and the operating speeds.
    """
    psi, phi, v, w, pd = z
    speeds = (v, w, pd)
    order = {v: 0, w: 1, pd: 2}
    ops = sm.symbols("v_i psi_dot_i phi_dot_i", real=True)
    alpha = model.params[-1]
    # Level ground (dynamics.py refuses a sloped sector model); the input and disturbance
    # terms are the B and E columns, not part of the state columns.
    F = F.xreplace({alpha: 0, **{s: 0 for s in (*inputs, *model.disturbances)}})
    op = dict(zip(speeds, ops))
    columns = sm.zeros(3, 6)
    col = {v: 1, w: 3, pd: 5}
    for k in range(3):
        poly = sm.Poly(sm.expand(F[k]), *speeds)
        for monom, coeff in poly.terms():
            degree = sum(monom)
            if coeff.has(psi):
                raise ValueError("sector model needs a level ground (slope 0)")
            present = [s for s, e in zip(speeds, monom) for _ in range(e)]
            if degree == 0:
                if at_zero:
                    columns[k, 4] += sm.diff(coeff, phi).subs(phi, 0)
                else:
                    columns[k, 4] += coeff / phi
            elif degree == 1:
                c = coeff.subs(phi, 0) if at_zero else coeff
                columns[k, col[present[0]]] += c
            elif degree == 2:
                a, b = sorted(present, key=lambda s: (s == pd, order[s]))
                if at_zero:
                    columns[k, 4] += sm.diff(coeff, phi).subs(phi, 0) * op[a] * op[b]
                else:
                    columns[k, col[b]] += coeff * op[a]
            else:
                raise ValueError(f"unexpected speed degree {degree} in the forcing")
    return columns, ops


def _emit(name: str, args: list[str], outputs: list[sm.Expr], doc: str) -> str:
    printer = _Printer()
    replacements, reduced = sm.cse(outputs, symbols=sm.numbered_symbols("t"), optimizations="basic")
    lines = [f"def {name}({', '.join(args)}):", f'    """{doc}"""']
    for sym, expr in replacements:
        lines.append(f"    {sym} = {printer.doprint(expr)}")
    rendered = [printer.doprint(e) if e != 0 else "0.0 * phi" if "phi" in args else "0.0"
                for e in reduced]
    lines.append("    return (")
    lines.extend(f"        {r}," for r in rendered)
    lines.append("    )")
    return "\n".join(lines) + "\n"


def _hoist(exprs: list[sm.Expr], params: set[sm.Symbol]) -> tuple[list[sm.Expr],
                                                                  list[tuple[sm.Symbol,
                                                                             sm.Expr]]]:
    """Replace every maximal subexpression of the parameters alone by a symbol ``k<i>``.

    In a product, the factors free of state and input symbols are grouped into one
    (``2*J_r*N_g*x/R`` becomes ``k3*x``); a sum is collected by the non-constant part of its
    terms (``I_r*x - I_y*x`` becomes ``k4*x``). Returns the rewritten expressions and the
    definitions, in order.
    """
    defs: dict[sm.Expr, sm.Symbol] = {}
    order: list[tuple[sm.Symbol, sm.Expr]] = []

    def const(e: sm.Expr) -> bool:
        return e.free_symbols <= params

    def name(e: sm.Expr) -> sm.Expr:
        if e.is_Atom or (e.is_Mul and len(e.args) == 2 and e.args[0].is_Number
                         and e.args[1].is_Atom):
            return e          # a number, a parameter, or number * parameter: kept inline
        if e not in defs:
            sym = sm.Symbol(f"k{len(order)}", real=True)
            defs[e] = sym
            order.append((sym, e))
        return defs[e]

    def visit(e: sm.Expr) -> sm.Expr:
        if e.is_Atom:
            return e
        if const(e):
            return name(e)
        if e.is_Add:      # collect the terms by their non-constant part: sum(k_i * part_i)
            groups: dict[sm.Expr, list[sm.Expr]] = {}
            for a in e.args:
                c, part = a.as_independent(*(a.free_symbols - params), as_Add=False)
                groups.setdefault(visit(part), []).append(c)
            return sm.Add(*(name(sm.Add(*cs)) * part for part, cs in groups.items()))
        if e.is_Mul:
            fixed = [a for a in e.args if const(a)]
            rest = [visit(a) for a in e.args if not const(a)]
            if fixed:
                rest.insert(0, name(e.func(*fixed)))
            return e.func(*rest)
        return e.func(*[visit(a) for a in e.args])

    return [visit(e) for e in exprs], order


def _emit_split(tag: str, acc: list[sm.Expr], z: tuple, inputs: tuple, dist: tuple,
                params: tuple, level: bool) -> str:
    """``constants_<tag>`` and ``accelerations_<tag>`` (module docstring)."""
    psi, phi = z[0], z[1]
    pset = set(params)
    s_psi, c_psi, s_phi, c_phi = sm.symbols("s_psi c_psi s_phi c_phi", real=True)
    trig = {sm.sin(phi): s_phi, sm.cos(phi): c_phi, sm.sin(psi): s_psi, sm.cos(psi): c_psi}
    if level:
        acc = [e.xreplace({params[-1]: 0}) for e in acc]
    acc = [e.xreplace(trig) for e in acc]
    for e in acc:
        if e.has(phi) or e.has(psi):
            raise ValueError("the accelerations use psi or phi outside sin/cos")
        if level and e.has(s_psi, c_psi):
            raise ValueError("the level-ground accelerations still depend on psi")
    reduced, defs = _hoist(acc, pset)
    used = set().union(*(e.free_symbols for e in reduced))
    direct = [s for s in params if s in used]
    hoisted = [k for k, _ in defs if k in used]
    names = [str(s) for s in (*direct, *hoisted)]
    pnames = [str(s) for s in params]
    trig_args = ["s_phi", "c_phi"] if level else ["s_psi", "c_psi", "s_phi", "c_phi"]
    args = [*trig_args, "v", "psi_dot", "phi_dot", *(str(s) for s in (*inputs, *dist))]
    # the constants: cse over the definitions the step function needs
    printer = _Printer()
    reps, red = sm.cse([e for k, e in defs if k in used], symbols=sm.numbered_symbols("t"),
                       optimizations="basic")
    lines = [f"CONSTANTS_{tag.upper()} = {tuple(names)!r}", "", "",
             f"def constants_{tag}({', '.join(pnames)}):",
             f'    """Per-robot constants of accelerations_{tag} (CONSTANTS_{tag.upper()} '
             f'order){" at slope 0" if level else ""}."""']
    lines += [f"    {sym} = {printer.doprint(ex)}" for sym, ex in reps]
    lines += [f"    {k} = {printer.doprint(ex)}" for k, ex in zip(hoisted, red)]
    lines.append("    return (")
    lines.extend(f"        {n}," for n in names)
    lines.append("    )")
    doc = (f"Accelerations (v', psi_dot', phi_dot'){' at slope 0' if level else ''} from "
           f"constants_{tag}(*p) and the sines/cosines of the angles.")
    step = _emit(f"accelerations_{tag}", [*args, *names], reduced, doc)
    # the same, its constants read from a structure-of-arrays block C[b, i + j*w]
    doc_at = (f"accelerations_{tag} with constant j read from C[b, i + j*w] "
              f"(CONSTANTS_{tag.upper()} order): robots laid out in blocks.")
    at = _emit(f"accelerations_{tag}_at", [*args, "C", "b", "i", "w"], reduced, doc_at)
    at_lines = at.split("\n")    # def line, docstring, body
    unpack = [f"    {n} = C[b, i{'' if j == 0 else ' + w' if j == 1 else f' + {j}*w'}]"
              for j, n in enumerate(names)]
    at = "\n".join([*at_lines[:2], *unpack, *at_lines[2:]])
    return "\n".join(lines) + "\n\n\n" + step + "\n\n" + at


def _emit_torque_split(torque: tuple, params: tuple) -> str:
    """``torque_constants(*p)`` and ``wheel_torque_at(v, psi_dot, phi_dot, u_l, u_r, C, b,
    i, w)``: the motor law with its parameter-only subexpressions hoisted (module
    docstring)."""
    reduced, defs = _hoist(list(torque), set(params))
    used = set().union(*(e.free_symbols for e in reduced))
    direct = [s for s in params if s in used]
    hoisted = [k for k, _ in defs if k in used]
    names = [str(s) for s in (*direct, *hoisted)]
    printer = _Printer()
    lines = [f"TORQUE_CONSTANTS = {tuple(names)!r}", "", "",
             f"def torque_constants({', '.join(str(s) for s in params)}):",
             '    """Per-robot constants of wheel_torque_at (TORQUE_CONSTANTS order)."""']
    lines += [f"    {k} = {printer.doprint(ex)}" for k, ex in defs if k in used]
    lines.append("    return (" + "".join(f"{n}, " for n in names) + ")")
    at = _emit("wheel_torque_at", ["v", "psi_dot", "phi_dot", "u_l", "u_r", "C", "b", "i",
                                   "w"], reduced,
               "wheel_torque with constant j read from C[b, i + j*w] (TORQUE_CONSTANTS "
               "order): robots laid out in blocks.")
    at_lines = at.split("\n")
    unpack = [f"    {n} = C[b, i{'' if j == 0 else ' + w' if j == 1 else f' + {j}*w'}]"
              for j, n in enumerate(names)]
    at = "\n".join([*at_lines[:2], *unpack, *at_lines[2:]])
    return "\n".join(lines) + "\n\n\n" + at


def generate(kind: str, model: symbolic.SymbolicModel | None = None) -> str:
    """Source text of the generated module for ``kind`` ('torque' or 'voltage')."""
    if kind not in KINDS:
        raise ValueError(f"kind must be one of {KINDS}; got {kind!r}")
    model = model or symbolic.derive()
    F, inputs, current, torque, z = _variant(model, kind)
    phi = z[1]
    M = model.mass_matrix
    f_b, f_l, f_r = model.disturbances
    pnames = [str(s) for s in model.params]
    state_args = ["psi", "phi", "v", "psi_dot", "phi_dot"]
    full_args = [*state_args, "u_l", "u_r", "f_b", "f_l", "f_r", *pnames]

    acc = _solve3(M, F)
    # Exact Jacobian: d(acc)/dz = M^-1 (dF/dz - dM/dz acc), acc kept as the solved expression
    # by reusing symbols a0..a2 (cse then shares the work with the solve).
    a = sm.Matrix(sm.symbols("a0:3"))
    jac_out: list[sm.Expr] = []
    cols = []
    for zz in z:
        cols.append(_solve3(M, F.diff(zz) - M.diff(zz) * a))
    for uu in inputs:
        cols.append(_solve3(M, F.diff(uu)))
    for dd in (f_b, f_l, f_r):
        cols.append(_solve3(M, F.diff(dd)))
    for group in (range(0, 5), range(5, 7), range(7, 10)):
        for row in range(3):
            for c in group:
                jac_out.append(cols[c][row])
    jac_out = [e.xreplace(dict(zip(a, acc))) for e in jac_out]

    sec, ops = sector_columns(model, F, z, inputs, at_zero=False)
    sec0, _ = sector_columns(model, F, z, inputs, at_zero=True)
    bsec = [F[k].diff(uu) for k in range(3) for uu in inputs]
    op_args = [str(s) for s in ops]

    blocks = [
        _emit("accelerations", full_args, list(acc),
              "Accelerations (v', psi_dot', phi_dot') in m/s^2 and rad/s^2."),
        _emit("jacobian", full_args, jac_out,
              "30 partial derivatives of the accelerations: 3x5 state, 3x2 input, "
              "3x3 disturbance."),
        _emit("mass_matrix", ["phi", *pnames], [M[i, j] for i in range(3) for j in range(3)],
              "Mass matrix M(phi) of the speeds (v, psi_dot, phi_dot), row-major 3x3."),
        _emit("energy", ["X", *state_args, *pnames],
              [model.energy.xreplace({model.X: sm.Symbol("X", real=True)})],
              "Kinetic plus potential energy, J (X: world position along n1, for a slope)."),
        _emit("motor_current", ["v", "psi_dot", "phi_dot", "u_l", "u_r", *pnames],
              [c.xreplace({}) for c in current],
              "Armature currents (left, right), A; zero for torque inputs."),
        _emit("wheel_torque", ["v", "psi_dot", "phi_dot", "u_l", "u_r", *pnames],
              list(torque),
              "Motor torques on the wheels (left, right), N m: the inputs themselves for "
              "torque inputs, N_g K_t i for motor voltages (the motor law)."),
        _emit("sector", ["phi", *op_args, *pnames],
              [*list(sec), *bsec],
              "Sector model (Muhammad et al. 2013), phi != 0: forcing 3x6, then inputs 3x2."),
        _emit("sector_at_zero", ["phi", *op_args, *pnames],
              [*list(sec0), *[b.subs(phi, 0) for b in bsec]],
              "Sector model (Muhammad et al. 2013) at phi = 0 (phi: a dummy argument of value 0)."),
        _emit_torque_split(torque, model.params),
        _emit_split("sloped", list(acc), z, inputs, (f_b, f_l, f_r), model.params, False),
        _emit_split("level", list(acc), z, inputs, (f_b, f_l, f_r), model.params, True),
    ]
    source_hash = hashlib.sha256(inspect.getsource(symbolic).encode()).hexdigest()[:16]
    header = (
        f'"""GENERATED by twipkit.model.codegen from twipkit.model.symbolic -- do not edit.\n\n'
        f"Inputs: {'wheel torques (N m)' if kind == 'torque' else 'motor voltages (V)'}. "
        f"Parameters in twipkit.params.PARAM_NAMES order.\n"
        f'symbolic.py sha256: {source_hash}\n"""\n\n'
        "from numpy import cos, sin\n\n"
        f"KIND = {kind!r}\n"
        f"SOURCE_HASH = {source_hash!r}\n\n\n"
    )
    return header + "\n\n".join(blocks)


def write_all() -> list[Path]:
    """Regenerate every generated module; returns their paths."""
    GENERATED_DIR.mkdir(exist_ok=True)
    model = symbolic.derive()
    paths = []
    for kind in KINDS:
        path = GENERATED_DIR / f"{kind}.py"
        path.write_text(generate(kind, model), encoding="utf-8")
        paths.append(path)
    init = GENERATED_DIR / "__init__.py"
    if not init.exists():
        init.write_text('"""Generated numeric model code (see twipkit.model.codegen)."""\n')
    return paths


if __name__ == "__main__":  # pragma: no cover
    for written in write_all():
        print(written, file=sys.stdout)
