"""The shape of the package: one derivation per design, and imports that follow the flow.

* One ``build`` derives the device once: the device, the rollers' sizes and the layout are each
  computed one time (counted through the derivation's own functions).
* No module imports another module of the package inside a function (that hides a loop between
  layers), except to defer a heavy optional dependency (:data:`DEFERRED`).
* Imports run down the flow only: design -> model -> sizes -> device -> parts -> assembly/build ->
  sweep/plan -> controller -> commands (:data:`LAYERS`); an import from a lower layer of a higher
  one fails the test. Imports under ``if TYPE_CHECKING:`` (annotations only) are not imports.
"""

from __future__ import annotations

import ast
import importlib
from pathlib import Path

import pytest

from vinedesign.cli import main
from vinedesign.device import DERIVATIONS, clear_cache

# the module, not the function of the same name that vinedesign.device exports
derive_module = importlib.import_module("vinedesign.device.derive")
PACKAGE = Path(__file__).resolve().parents[1] / "vinedesign"
#: Layers, lowest first: a module may import its own layer and those before it.
LAYERS = [
    ("vinedesign", "vinedesign.errors", "vinedesign.limits", "vinedesign.contract", "vinedesign.kernel", "vinedesign.inputs",
     "vinedesign.output",
     "vinedesign.exchange"),
    ("vinedesign.design",),
    ("vinedesign.model",),
    ("vinedesign.sizes",),
    ("vinedesign.device",),
    ("vinedesign.parts",),
    ("vinedesign.assembly", "vinedesign.build"),
    ("vinedesign.sweep", "vinedesign.plan", "vinedesign.plan3d", "vinedesign.track"),
    ("vinedesign.controller",),
    ("vinedesign.loop",),
    ("vinedesign.web", "vinedesign.kit", "vinedesign.optimise"),
    ("vinedesign.commands", "vinedesign.cli", "vinedesign.__main__"),
]
#: Package modules that may be imported inside a function because they pull in a heavy optional
#: dependency (the web server's framework, the emulator's node harness, the mesh kernel for the
#: one option of ``predict`` that the mesh check referees).
DEFERRED = {"vinedesign.web", "vinedesign.web.server", "vinedesign.web.app", "vinedesign.controller.pico",
            "vinedesign.assembly.inverse"}


def layer_of(module: str) -> int:
    best, depth = None, -1
    for i, names in enumerate(LAYERS):
        for n in names:
            if (module == n or module.startswith(n + ".")) and len(n) > depth:
                best, depth = i, len(n)
    assert best is not None, f"{module} is in no layer of tests/test_architecture.py: add it"
    return best


def module_name(path: Path) -> str:
    rel = path.relative_to(PACKAGE.parent).with_suffix("")
    parts = list(rel.parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def _imports(tree: ast.AST, module: str, package_of: str):
    """(lineno, imported module, inside a function?) for every package import outside TYPE_CHECKING."""
    out = []

    def visit(node, in_function):
        for child in ast.iter_child_nodes(node):
            if isinstance(child, ast.If) and "TYPE_CHECKING" in ast.unparse(child.test):
                continue
            fn = in_function or isinstance(child, (ast.FunctionDef, ast.AsyncFunctionDef))
            if isinstance(child, ast.ImportFrom):
                if child.level:
                    base = package_of.split(".")[: len(package_of.split(".")) - child.level + 1]
                    name = ".".join(base + ([child.module] if child.module else []))
                else:
                    name = child.module or ""
                if name.startswith("vinedesign"):
                    out.append((child.lineno, name, fn))
            elif isinstance(child, ast.Import):
                out.extend((child.lineno, a.name, fn) for a in child.names if a.name.startswith("vinedesign"))
            visit(child, fn)

    visit(tree, False)
    return out


def _all_imports():
    for path in sorted(PACKAGE.rglob("*.py")):
        module = module_name(path)
        package_of = module if path.name == "__init__.py" else module.rpartition(".")[0]
        yield path, module, _imports(ast.parse(path.read_text(encoding="utf-8")), module, package_of)


def test_no_package_import_inside_a_function():
    hits = [f"{path.relative_to(PACKAGE.parent)}:{line} imports {name}"
            for path, module, imports in _all_imports() for line, name, fn in imports if fn and name not in DEFERRED]
    assert not hits, "imports of the package inside functions:\n" + "\n".join(hits)


def test_imports_run_down_the_flow():
    hits = []
    for path, module, imports in _all_imports():
        mine = layer_of(module)
        for line, name, _ in imports:
            if layer_of(name) > mine:
                hits.append(f"{path.relative_to(PACKAGE.parent)}:{line}: {module} (layer {mine}) imports {name} "
                            f"(layer {layer_of(name)})")
    assert not hits, "imports from a lower layer up to a higher one:\n" + "\n".join(hits)


def test_one_build_derives_the_device_once(tmp_path, monkeypatch):
    calls = {"roller_dims": 0, "layout": 0}
    for name in calls:
        real = getattr(derive_module, name)

        def counted(*a, _real=real, _name=name, **k):
            calls[_name] += 1
            return _real(*a, **k)

        monkeypatch.setattr(derive_module, name, counted)
    clear_cache()
    before = DERIVATIONS["count"]
    assert main(["build", "--out", str(tmp_path / "out")]) == 0
    assert DERIVATIONS["count"] - before == 1
    assert calls == {"roller_dims": 1, "layout": 1}
    # and the check and the prediction of the same design reuse it
    assert main(["predict", "--json"]) == 0
    assert DERIVATIONS["count"] - before == 1


@pytest.mark.parametrize("module", ["vinedesign.model", "vinedesign.model.fold", "vinedesign.device.predict"])
def test_prediction_never_imports_the_mesh_kernel(module):
    path = PACKAGE.parent / (module.replace(".", "/") + ".py")
    if not path.exists():
        path = PACKAGE.parent / module.replace(".", "/") / "__init__.py"
    names = [name for _, name, _ in _imports(ast.parse(path.read_text()), module, module.rpartition(".")[0])]
    assert not [n for n in names if n.startswith(("vinedesign.kernel", "vinedesign.parts"))]


def test_an_installed_package_exports_a_configuration(tmp_path):
    """The firmware the tool validates against, and the reference design, ship as package data: a
    wheel installed outside the checkout exports controller.json from another folder."""
    import subprocess
    import sys

    root = PACKAGE.parent
    subprocess.run([sys.executable, "-m", "pip", "wheel", "-q", "--no-deps", "-w",
                    str(tmp_path / "whl"), str(root)], check=True, capture_output=True, timeout=300)
    wheel = next((tmp_path / "whl").glob("vinedesign-*.whl"))
    subprocess.run([sys.executable, "-m", "pip", "install", "-q", "--no-deps", "--target", str(tmp_path / "site"),
                    str(wheel)], check=True, capture_output=True, timeout=300)
    env = {"PYTHONPATH": str(tmp_path / "site"), "PATH": "/usr/bin:/bin"}
    run = subprocess.run([sys.executable, "-c", "import vinedesign, sys; from vinedesign.cli import main; "
                          "print(vinedesign.__file__); sys.exit(main(['config', '--out', 'cfg']))"],
                         cwd=tmp_path, env=env, capture_output=True, text=True, timeout=300)
    assert run.returncode == 0, run.stderr
    assert run.stdout.splitlines()[0].startswith(str(tmp_path / "site"))
    assert (tmp_path / "cfg" / "controller.json").is_file()


#: What a whole command loads, seen from a fresh interpreter's ``sys.modules``: the start-up
#: commands load no numpy; prediction, planning and the controller export load no mesh kernel
#: (neither :mod:`vinedesign.kernel`, :mod:`vinedesign.parts` nor manifold3d).
_LOADED = r"""
import contextlib, io, json, sys
from vinedesign.cli import main
try:
    with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(io.StringIO()):
        rc = main(sys.argv[1:])
except SystemExit as exc:
    rc = exc.code
print(json.dumps({"rc": rc, "modules": sorted(sys.modules)}))
"""
KERNEL = ("manifold3d", "trimesh", "vinedesign.kernel", "vinedesign.parts", "vinedesign.assembly", "vinedesign.build")


def _loaded(tmp_path, *argv):
    import json
    import subprocess
    import sys

    run = subprocess.run([sys.executable, "-c", _LOADED, *argv], cwd=tmp_path, capture_output=True, text=True,
                         timeout=600)
    assert run.returncode == 0, run.stderr
    out = json.loads(run.stdout.splitlines()[-1])
    return out["rc"], out["modules"]


@pytest.mark.parametrize("argv", [["--version"], ["--help"], []])
def test_start_up_loads_no_numpy(tmp_path, argv):
    rc, modules = _loaded(tmp_path, *argv)
    assert rc in (0, 2)
    heavy = [m for m in modules if m.split(".")[0] in ("numpy", "scipy", "manifold3d", "trimesh", "shapely")]
    assert not heavy, f"vinedesign {' '.join(argv)} loads {heavy[:5]}"
    assert not [m for m in modules if m.startswith("vinedesign.commands.")]


@pytest.mark.parametrize("argv", [
    ["predict", "--json"],
    ["plan", "--start", "0,0,0", "--goal", "800,300", "--json"],
    ["config", "--out", "cfg"],
])
def test_prediction_planning_and_export_load_no_kernel(tmp_path, argv):
    rc, modules = _loaded(tmp_path, *argv)
    assert rc == 0
    loaded = [m for m in modules if m.startswith(KERNEL)]
    assert not loaded, f"vinedesign {' '.join(argv)} loads the mesh kernel: {loaded[:6]}"
    # and only its own command module
    assert [m for m in modules if m.startswith("vinedesign.commands.") and m != "vinedesign.commands.common"] == \
        [f"vinedesign.commands.{'controller' if argv[0] == 'config' else argv[0]}"]


def test_the_architecture_doc_names_every_layer_in_order():
    """docs/architecture.md's table lists the layers of LAYERS, in the same order."""
    text = (PACKAGE.parent / "docs" / "architecture.md").read_text(encoding="utf-8")
    table = [line for line in text.splitlines() if line.startswith("| ") and "---" not in line][1:]
    assert len(table) == len(LAYERS)
    for row, names in zip(table, LAYERS):
        for name in names:
            if name in ("vinedesign", "vinedesign.__main__"):
                continue
            short = name.removeprefix("vinedesign.")
            assert f"`{short}" in row or f"`{short.replace('.', '/')}" in row, f"{name} is not in the row {row!r}"
