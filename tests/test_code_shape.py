"""The shape a reader can take in: short functions where the decisions live, short
parameter lists everywhere (figure helpers excepted: a plot takes its styling by name)."""

import ast
from pathlib import Path

PACKAGE = Path(__file__).resolve().parents[1] / "react_mpc"
DECISION_CORE = ("planner", "risk")  # the folders whose functions stay within MAX_LINES
MAX_LINES = 60
MAX_PARAMETERS = 8
FIGURE_HELPERS = ("figures.py",)


def functions():
    for path in sorted(PACKAGE.rglob("*.py")):
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                yield path.relative_to(PACKAGE), node


def parameters(node) -> int:
    a = node.args
    names = [arg.arg for arg in a.posonlyargs + a.args]
    count = len(names) + len(a.kwonlyargs) + (a.vararg is not None) + (a.kwarg is not None)
    return count - (1 if names and names[0] in ("self", "cls") else 0)


def test_no_function_of_the_decision_core_is_long():
    long = [f"{path}:{node.lineno} {node.name} ({node.end_lineno - node.lineno + 1} lines)"
            for path, node in functions() if path.parts[0] in DECISION_CORE
            and node.end_lineno - node.lineno + 1 > MAX_LINES]
    assert not long, f"functions over {MAX_LINES} lines: {long}"


def test_no_function_takes_a_long_list_of_parameters():
    wide = [f"{path}:{node.lineno} {node.name} ({parameters(node)})" for path, node in functions()
            if str(path) not in FIGURE_HELPERS and parameters(node) > MAX_PARAMETERS]
    assert not wide, f"functions with over {MAX_PARAMETERS} parameters: {wide}"


#: The modules that may read the road's exact segment curvature: the road itself and the
#: simulated world moving participants along it (design choice 54).
EXACT_GEOMETRY = ("lanes.py", "scene.py", "sim/behaviours.py")


def test_every_driver_and_model_reads_one_curvature():
    """The planner, its fallback, the baseline drivers, the prediction and REACT's preview
    read the road's curvature in one way: ``Road.mean_curvature`` at the road's own window
    (its path's smoothing) — no segment curvature, no window of their own."""
    readers = []
    for path in sorted(PACKAGE.rglob("*.py")):
        name = str(path.relative_to(PACKAGE))
        if name in EXACT_GEOMETRY:
            continue
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if not (isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute)):
                continue
            method = node.func.attr
            if method in ("curvature_along", "curvature_at") or (
                    method == "mean_curvature" and (len(node.args) > 1 or node.keywords)):
                readers.append(f"{name}:{node.lineno} {method}")
    assert not readers, f"curvature read other than Road.mean_curvature(s): {readers}"
