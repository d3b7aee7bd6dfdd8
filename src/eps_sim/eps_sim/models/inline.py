"""A model step's float form, with the ``ops`` calls written in place: how a single run runs fast.

A model's step is written once, with the few operations that differ between floats and arrays
of variants spelt ``ops.clip(...)``, ``ops.where(...)`` ... (eps_sim.models.ops). On floats each
such call is a Python call around one expression, and a step makes a dozen of them. Decorating
the step with :func:`scalar_inlined` keeps its source as the one statement and runs, when its
ops are :data:`~eps_sim.models.ops.SCALAR`, a copy of that source in which each call of a
single-expression operation of :class:`~eps_sim.models.ops.ScalarOps` is replaced by that
operation's expression with the call's arguments put in::

    ops.clip(x * g, 0.0, 1.0)   ->   (0.0 if (_clip_value_1 := x * g) < 0.0
                                      else (1.0 if _clip_value_1 > 1.0 else _clip_value_1))

The same floats come out, bit for bit: the same operations on the same values. With other ops
(ARRAY, DUAL) the decorated function calls the step as written. The copy is made from the
function's own source (``inspect.getsource``) at import, compiled under the source file's name
with its line numbers, so a traceback or a profiler points at the lines a reader sees.

Rules, checked when the copy is made (a step that breaks them raises at import):
- ``ops`` is a parameter of the function, or the function is a method whose first statement
  reading it is ``ops = self._ops``; the function has no closure (no ``super()``);
- arguments of an inlined call are expressions without side effects (they may be evaluated in
  another order, a repeated simple one more than once, an unused one not at all); an argument
  used more than once that is not a name, constant or attribute is evaluated once, into a
  ``_<operation>_<parameter>_<n>`` local, and only where the operation uses it unconditionally
  first (``clip``'s value); otherwise the call is left as a call.
Operations with statements or their own scopes (``segment``, ``blend``) stay calls.

:func:`unrolled` does the like for a state of known length: it writes each ``[e for a, b in
zip(x, y)]`` of a function (an integrator's stage, eps_sim.models.integrators) as the list
``[e(x[0], y[0]), ..., e(x[n-1], y[n-1])]``, without the comprehension's function call and loop.
"""
from __future__ import annotations

import ast
import functools
import inspect
import itertools
import textwrap
from typing import Any, Callable

from .ops import SCALAR, ScalarOps


def _expression_forms() -> dict[str, tuple[list[str], ast.expr]]:
    """{operation: (parameter names, its one expression)} of ScalarOps' single-return operations
    whose expression binds no names (no comprehension, lambda or ``:=``)."""
    forms = {}
    for name, member in vars(ScalarOps).items():
        if not isinstance(member, staticmethod) or not inspect.isfunction(member.__func__):
            continue
        definition = ast.parse(textwrap.dedent(inspect.getsource(member.__func__))).body[0]
        body = [s for s in definition.body if not (isinstance(s, ast.Expr) and isinstance(s.value, ast.Constant))]
        if len(body) != 1 or not isinstance(body[0], ast.Return) or body[0].value is None:
            continue
        if any(isinstance(node, (ast.comprehension, ast.Lambda, ast.NamedExpr)) for node in ast.walk(body[0])):
            continue
        forms[name] = ([a.arg for a in definition.args.args], body[0].value)
    return forms


_FORMS = _expression_forms()
#: The operations written in place (the others stay calls).
INLINED_OPERATIONS = frozenset(_FORMS)
_TEMPORARIES = itertools.count(1)


def _simple(node: ast.AST) -> bool:
    """A name, a constant or an attribute of one: cheap to evaluate again, and always the same."""
    while isinstance(node, ast.Attribute):
        node = node.value
    return isinstance(node, (ast.Name, ast.Constant))


def _first_use_unconditional(body: ast.AST, parameter: str) -> bool:
    """Whether the first use of ``parameter`` in evaluation order is always evaluated."""
    def visit(node: ast.AST, conditional: bool) -> bool | None:
        if isinstance(node, ast.Name) and node.id == parameter:
            return not conditional
        if isinstance(node, ast.IfExp):
            children = [(node.test, conditional), (node.body, True), (node.orelse, True)]
        elif isinstance(node, ast.BoolOp):
            children = [(v, conditional or i > 0) for i, v in enumerate(node.values)]
        elif isinstance(node, ast.Compare):
            children = [(node.left, conditional)] + [(c, conditional or i > 0) for i, c in enumerate(node.comparators)]
        else:
            children = [(child, conditional) for child in ast.iter_child_nodes(node)]
        for child, child_conditional in children:
            found = visit(child, child_conditional)
            if found is not None:
                return found
        return None
    return bool(visit(body, False))


class _Inliner(ast.NodeTransformer):
    """Replace ``ops.<operation>(...)`` by the operation's expression (see the module docstring)."""

    def visit_Call(self, node: ast.Call) -> ast.AST:
        self.generic_visit(node)   # inner calls first: their expressions become this one's arguments
        function = node.func
        if not (isinstance(function, ast.Attribute) and isinstance(function.value, ast.Name)
                and function.value.id == "ops" and function.attr in _FORMS and not node.keywords
                and not any(isinstance(a, ast.Starred) for a in node.args)):
            return node
        parameters, expression = _FORMS[function.attr]
        if len(node.args) != len(parameters):
            return node
        uses = {p: sum(isinstance(n, ast.Name) and n.id == p for n in ast.walk(expression)) for p in parameters}
        bound = {}
        for parameter, argument in zip(parameters, node.args):
            if uses[parameter] <= 1 or _simple(argument):
                bound[parameter] = (argument, None)
            elif _first_use_unconditional(expression, parameter):
                bound[parameter] = (argument, f"_{function.attr}_{parameter}_{next(_TEMPORARIES)}")
            else:
                return node   # would evaluate a compound argument in a branch, or twice: keep the call
        first_seen: set[str] = set()

        class Substitute(ast.NodeTransformer):
            def visit_Name(self, name: ast.Name) -> ast.AST:
                if name.id not in bound:
                    return name
                argument, temporary = bound[name.id]
                if temporary is None:
                    return _copy(argument)
                if name.id in first_seen:
                    return ast.Name(id=temporary, ctx=ast.Load())
                first_seen.add(name.id)
                return ast.NamedExpr(target=ast.Name(id=temporary, ctx=ast.Store()), value=_copy(argument))

        # visit in evaluation order so that the first use binds the temporary: fields of IfExp are
        # (test, body, orelse), and of the other expression nodes in evaluation order too
        inlined = Substitute().visit(_copy(expression))
        return ast.copy_location(inlined, node)


def _copy(node: ast.AST) -> ast.AST:
    return ast.parse(ast.unparse(node), mode="eval").body


def _definition(function: Callable, transform: str) -> tuple[ast.FunctionDef, int]:
    """``function``'s own ``def`` (from its source) without decorators and annotations, and the
    line it starts on; ``transform`` names the caller in the errors."""
    if function.__code__.co_freevars:
        raise TypeError(f"{function.__qualname__}: {transform} takes no closures ({function.__code__.co_freevars})")
    lines, first_line = inspect.getsourcelines(function)
    definition = ast.parse(textwrap.dedent("".join(lines))).body[0]
    assert isinstance(definition, ast.FunctionDef), function.__qualname__
    definition.decorator_list = []
    for argument in ast.walk(definition.args):
        if isinstance(argument, ast.arg):
            argument.annotation = None
    definition.returns = None
    return definition, first_line


def _compiled(function: Callable, statement: ast.stmt, first_line: int, name: str, *arguments: Any) -> Callable:
    """Compile ``statement`` (a ``def name`` or a factory ``def name(*arguments)`` returning one)
    under ``function``'s file, lines from ``first_line``, in its globals; the function it makes,
    with ``function``'s defaults, names and docstring and ``__wrapped__ = function``."""
    module = ast.Module(body=[statement], type_ignores=[])
    ast.fix_missing_locations(module)
    ast.increment_lineno(module, first_line - 1)
    namespace: dict[str, Any] = {}
    exec(compile(module, inspect.getsourcefile(function) or "<eps_sim.models.inline>", "exec"),  # noqa: S102
         function.__globals__, namespace)
    made = namespace[name](*arguments) if arguments else namespace[name]
    made.__defaults__ = function.__defaults__
    made.__kwdefaults__ = function.__kwdefaults__
    made.__module__ = function.__module__
    made.__qualname__ = function.__qualname__
    made.__doc__ = function.__doc__
    made.__wrapped__ = function
    return made


def scalar_inlined(function: Callable) -> Callable:
    """``function``, running its float form (the ``ops`` calls written in place) when its ops are
    SCALAR, and itself otherwise; see the module docstring. The original is ``__wrapped__``."""
    definition, first_line = _definition(function, "scalar_inlined")
    names = [a.arg for a in definition.args.posonlyargs + definition.args.args]
    if "ops" in names:
        guard_on = "ops"
    elif names and names[0] == "self" and _reads_self_ops(definition):
        guard_on = "self._ops"
    else:
        raise TypeError(f"{function.__qualname__}: scalar_inlined needs an ops parameter or ops = self._ops")
    _Inliner().visit(definition)
    # with other ops, the function as written: if <ops> is not SCALAR: return as_written(<the same arguments>)
    arguments = definition.args
    call_arguments = ", ".join(names + ([f"*{arguments.vararg.arg}"] if arguments.vararg else [])
                               + [f"{a.arg}={a.arg}" for a in arguments.kwonlyargs]
                               + ([f"**{arguments.kwarg.arg}"] if arguments.kwarg else []))
    guard = ast.parse(f"if {guard_on} is not _SCALAR:\n    return _as_written({call_arguments})").body[0]
    docstring = (definition.body[:1] if definition.body and isinstance(definition.body[0], ast.Expr)
                 and isinstance(definition.body[0].value, ast.Constant) else [])
    definition.body[len(docstring):len(docstring)] = [guard]
    # SCALAR and the function as written reach the float form as closure cells (the fastest load);
    # the guard and factory lines carry the def's line: a traceback through them names the def
    factory = ast.parse("def _make(_SCALAR, _as_written):\n    pass").body[0]
    factory.body = [definition, ast.parse(f"return {definition.name}").body[0]]
    return _compiled(function, factory, first_line, "_make", SCALAR, function)


def _reads_self_ops(definition: ast.FunctionDef) -> bool:
    """Whether ``ops = self._ops`` is an assignment in the function."""
    return any(isinstance(s, ast.Assign) and ast.unparse(s) == "ops = self._ops" for s in ast.walk(definition))


class _Unroller(ast.NodeTransformer):
    """``[e for a, b in zip(x, y)]`` -> ``[e(x[0], y[0]), ..., e(x[n-1], y[n-1])]`` for n = length."""

    def __init__(self, length: int) -> None:
        self.length = length

    def visit_ListComp(self, node: ast.ListComp) -> ast.AST:
        self.generic_visit(node)
        if len(node.generators) != 1:
            return node
        loop = node.generators[0]
        source = loop.iter
        if (loop.ifs or loop.is_async or not isinstance(source, ast.Call) or not isinstance(source.func, ast.Name)
                or source.func.id != "zip" or source.keywords or not isinstance(loop.target, ast.Tuple)
                or len(loop.target.elts) != len(source.args)
                or not all(isinstance(t, ast.Name) for t in loop.target.elts)
                or not all(isinstance(a, ast.Name) for a in source.args)):
            return node
        sequences = {t.id: a.id for t, a in zip(loop.target.elts, source.args)}

        def element(index: int) -> ast.expr:
            class Subscripted(ast.NodeTransformer):
                def visit_Name(self, name: ast.Name) -> ast.AST:
                    if name.id not in sequences:
                        return name
                    return ast.Subscript(value=ast.Name(id=sequences[name.id], ctx=ast.Load()),
                                         slice=ast.Constant(index), ctx=ast.Load())
            return Subscripted().visit(_copy(node.elt))

        return ast.copy_location(ast.List(elts=[element(i) for i in range(self.length)], ctx=ast.Load()), node)


@functools.lru_cache(maxsize=None)
def unrolled(function: Callable, length: int) -> Callable:
    """``function`` for sequences of ``length`` entries, its comprehensions over ``zip`` of them
    unrolled (see the module docstring): the same operations in the same order, for floats,
    arrays of variants and Duals alike. A sequence of another length gives an IndexError or
    drops entries: the caller binds it for its state's length."""
    definition, first_line = _definition(function, "unrolled")
    _Unroller(length).visit(definition)
    made = _compiled(function, definition, first_line, definition.name)
    made.__qualname__ = f"{function.__qualname__}[{length}]"
    return made

