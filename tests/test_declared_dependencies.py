"""`pip install satsplat` users get only what pyproject.toml declares: every third-party module the
package imports must be a core dependency, or belong to the extra that the importing code is for."""

import ast
import re
import sys
import tomllib

from conftest import REPO

PYPROJECT = tomllib.loads((REPO / "pyproject.toml").read_text())
# import name -> distribution name, where they differ
DISTRIBUTION = {"cv2": "opencv-python-headless", "bpy_extras": "bpy", "mathutils": "bpy"}
# modules imported only by optional features, and the extra that installs them
EXTRA = {"bpy": "blender", "ultralytics": "train", "ray": "cluster"}


def _names(requirements):
    return {re.split(r"[<>=!~\[; ]", r, maxsplit=1)[0].strip().lower() for r in requirements}


def _guarded(tree):
    """Import nodes inside a ``try`` whose handlers catch ImportError: optional, with a fallback."""
    out = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Try):
            caught = set()
            for h in node.handlers:
                types = h.type.elts if isinstance(h.type, ast.Tuple) else [h.type]
                caught |= {t.id for t in types if isinstance(t, ast.Name)}
            if caught & {"ImportError", "ModuleNotFoundError"}:
                out |= {id(n) for stmt in node.body for n in ast.walk(stmt)}
    return out


def imported_modules(package, include_guarded=False):
    """Top-level third-party modules imported anywhere in ``package`` (inside functions too); without
    ``include_guarded``, not those imported only inside ``try: ... except ImportError``."""
    found = {}
    for path in package.rglob("*.py"):
        tree = ast.parse(path.read_text(), str(path))
        guarded = set() if include_guarded else _guarded(tree)
        for node in ast.walk(tree):
            if id(node) in guarded:
                continue
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                names = [node.module]
            else:
                continue
            for name in names:
                top = name.split(".")[0]
                if top not in sys.stdlib_module_names and top != package.name:
                    found.setdefault(top, set()).add(path.relative_to(package).parts[0])
    return found


def test_every_imported_module_is_declared():
    core = _names(PYPROJECT["project"]["dependencies"])
    extras = {k: _names(v) for k, v in PYPROJECT["project"]["optional-dependencies"].items()}
    missing = []
    for module, where in sorted(imported_modules(REPO / "satsplat_addon").items()):
        dist = DISTRIBUTION.get(module, module).lower()
        extra = EXTRA.get(DISTRIBUTION.get(module, module))
        if dist in core or (extra is not None and dist in extras.get(extra, set())):
            continue
        missing.append(f"{module} (imported in {sorted(where)})")
    assert not missing, "imported but not declared in pyproject.toml: " + ", ".join(missing)


def test_the_scan_sees_function_level_imports_and_guards(tmp_path):
    found = imported_modules(REPO / "satsplat_addon")
    # imported only inside functions: the scan must see them, or the test above proves nothing
    assert {"scipy", "numba", "cv2"} <= set(found)
    assert "os" not in found and "satsplat_addon" not in found
    # lpips is optional (LPIPS is reported as not computed without it): guarded, so not required
    assert "lpips" not in found and "lpips" in imported_modules(REPO / "satsplat_addon", include_guarded=True)
    pkg = tmp_path / "pkg"
    pkg.mkdir()
    (pkg / "a.py").write_text("def f():\n    try:\n        import opt\n    except ImportError:\n        pass\n"
                              "    try:\n        import req\n    except ValueError:\n        pass\n"
                              "    from needed.sub import x\n")
    assert set(imported_modules(pkg)) == {"req", "needed"}
