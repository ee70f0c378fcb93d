"""The project's import rules, read off the source: the core imports no bpy (checked in a
clean interpreter too); each core folder imports only its own layer and the layers below;
the add-on never imports the development package; scripts and the development package
import no test code; no test imports another test module."""

import ast
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
CORE = ROOT / "fibercloth_addon" / "core"
# Core folders by layer: a folder may import its own modules and any folder of a lower
# layer, never one of its own layer or above.
LAYERS = {"base": 0, "fiber": 1, "optics": 2, "textile": 2, "volume": 3, "lod": 4, "presets": 4}
BLENDER_MODULES = {"bpy", "bpy_extras", "mathutils", "bmesh", "gpu", "cycles"}


def imported_modules(path: Path, package: str) -> list[str]:
    """Absolute names of the modules ``path`` (in ``package``) imports, relative
    imports resolved; ``from x import y`` counts x.y too (y may be a module)."""
    found = []
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            found += [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                parent = package.split(".")[: len(package.split(".")) - node.level + 1]
                base = ".".join(parent + ([base] if base else []))
            found.append(base)
            found += [f"{base}.{a.name}" for a in node.names]
    return found


def package_of(path: Path) -> str:
    return ".".join(path.relative_to(ROOT).with_suffix("").parts[:-1])


def test_core_folders_are_layers_that_import_downwards():
    folders = {p.name for p in CORE.iterdir() if p.is_dir() and p.name != "__pycache__"}
    assert folders == set(LAYERS), "every core folder has a layer"
    assert [p.name for p in CORE.glob("*.py")] == ["__init__.py"], "core holds only folders"
    broken = []
    for path in sorted(CORE.rglob("*.py")):
        folder = path.relative_to(CORE).parts[0]
        if folder == "__init__.py":
            continue
        for name in imported_modules(path, package_of(path)):
            top = name.split(".")[0]
            if top in BLENDER_MODULES or name.startswith(
                ("fibercloth_addon.blender", "fibercloth_dev")
            ):
                broken.append(f"{path.relative_to(ROOT)} imports {name}")
            parts = name.split(".")
            if parts[:2] == ["fibercloth_addon", "core"] and len(parts) > 2:
                other = parts[2]
                if other != folder and LAYERS[other] >= LAYERS[folder]:
                    broken.append(f"{path.relative_to(ROOT)} ({folder}) imports {name} ({other})")
    assert broken == []


def test_the_addon_scripts_and_dev_package_import_no_tests():
    broken = []
    for folder in ("fibercloth_addon", "fibercloth_dev", "scripts", "blender_tests"):
        for path in sorted((ROOT / folder).rglob("*.py")):
            for name in imported_modules(path, package_of(path)):
                top = name.split(".")[0]
                if top.startswith("test_") or top == "blender_tests":
                    broken.append(f"{path.relative_to(ROOT)} imports {name}")
                if folder != "blender_tests" and top == "support":
                    broken.append(f"{path.relative_to(ROOT)} imports the tests' {name}")
                if folder == "fibercloth_addon" and top == "fibercloth_dev":
                    broken.append(f"{path.relative_to(ROOT)} imports {name} (not in the zip)")
    assert broken == []


def test_the_layout_page_names_every_module():
    """docs/layout.md, the newcomer's map, names every module of the add-on and of the
    development package (a new module without its line fails here)."""
    page = (ROOT / "docs" / "layout.md").read_text()
    modules = [
        p
        for folder in ("fibercloth_addon", "fibercloth_dev")
        for p in (ROOT / folder).rglob("*.py")
        if p.name != "__init__.py"
    ]
    assert [str(p.relative_to(ROOT)) for p in modules if f" {p.name} " not in page] == []


# Imports every core module in a clean interpreter (the code the checks below run after).
IMPORT_CORE = (
    "import importlib, pkgutil, sys, fibercloth_addon, fibercloth_addon.core as c\n"
    "names = [m.name for m in pkgutil.walk_packages(c.__path__, c.__name__ + '.')]\n"
    "for name in names:\n"
    "    importlib.import_module(name)\n"
)


def run_after_importing_core(code: str) -> str:
    """stdout of ``code`` run in a fresh interpreter after ``IMPORT_CORE``."""
    done = subprocess.run(
        [sys.executable, "-c", IMPORT_CORE + code], cwd=ROOT, capture_output=True, text=True
    )
    assert done.returncode == 0, done.stderr
    return done.stdout.strip()


def test_core_imports_no_bpy():
    printed = run_after_importing_core(
        "assert 'bpy' not in sys.modules, 'bpy imported'\nprint(len(names))"
    )
    assert int(printed) == len(list(CORE.rglob("*.py"))) - 1  # every module but core's own


def test_reload_follows_imports():
    """Reload Scripts reloads each module after those it imports from: in a clean
    interpreter, after reloading the package every module holds the reloaded classes
    of the modules it imports (a module reloaded before its dependency would keep the
    old class, and ``isinstance`` across modules would fail)."""
    printed = run_after_importing_core(
        "importlib.reload(fibercloth_addon)\n"
        "stale = []\n"
        "for name, module in list(sys.modules.items()):\n"
        "    if not name.startswith('fibercloth_addon.core.'):\n"
        "        continue\n"
        "    for key, value in vars(module).items():\n"
        "        home = getattr(value, '__module__', None)\n"
        "        if isinstance(value, type) and home in sys.modules and home != name:\n"
        "            if getattr(sys.modules[home], value.__name__, None) is not value:\n"
        "                stale.append(f'{name}.{key}')\n"
        "print(stale)"
    )
    assert printed == "[]"
