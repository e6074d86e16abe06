"""The public API: every exported name resolves, ``__all__`` is sorted, and ``import
handmodel`` is light (the heavy and optional dependencies load on first use)."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

import handmodel as hm

#: Modules ``import handmodel`` must not load: numpy and the kinematics stack load with
#: the first model, the optional extras with the feature that needs them.
HEAVY = (
    "numpy",
    "scipy",
    "pinocchio",
    "yourdfpy",
    "lxml",
    "mujoco",
    "matplotlib",
    "meshcat",
    "zmq",
    "PIL",
    "trimesh",
)


#: Run in a fresh interpreter: resolving every exported name imports every subpackage,
#: which would change what later tests in this process see (``handmodel.modelfile`` the
#: attribute versus the subpackage).
_PROBE = """
import importlib, json, pkgutil
import handmodel as hm
out = {"handmodel": {"all": list(hm.__all__), "missing": [], "dir": dir(hm)}}
out["handmodel"]["missing"] = [n for n in hm.__all__ if getattr(hm, n, None) is None]
for info in pkgutil.walk_packages(hm.__path__, "handmodel."):
    if not info.ispkg:
        continue
    try:
        module = importlib.import_module(info.name)
    except (ImportError, OptionalDependencyError):  # an extra that is not installed
        continue
    if hasattr(module, "__all__"):
        names = list(module.__all__)
        out[info.name] = {"all": names, "missing": [n for n in names if not hasattr(module, n)]}
print(json.dumps(out))
"""


@pytest.fixture(scope="module")
def exports() -> dict[str, dict[str, list[str]]]:
    """``{package: {"all": __all__, "missing": names that do not resolve}}``."""
    out = subprocess.run(
        [sys.executable, "-c", _PROBE], capture_output=True, text=True, check=True
    ).stdout
    return json.loads(out)


def _isort_key(name: str) -> tuple[int, str]:
    """``__all__`` order: constants, then classes, then the rest, each alphabetical."""
    if name.isupper():
        return 0, name
    return (1 if name[0].isupper() else 2), name


def test_every_root_name_resolves(exports):
    assert exports["handmodel"]["missing"] == []
    assert set(hm.__all__) <= set(exports["handmodel"]["dir"])


def test_root_lazy_names_are_exported():
    assert set(hm._LAZY) <= set(hm.__all__)


def test_unknown_root_name_raises_attribute_error():
    with pytest.raises(AttributeError, match="no attribute 'Fnger'"):
        hm.Fnger  # noqa: B018


def test_every_subpackage_name_resolves(exports):
    assert {"handmodel.sensing", "handmodel.estimation", "handmodel.model"} <= set(exports)
    missing = {p: e["missing"] for p, e in exports.items() if e["missing"]}
    assert not missing, f"__all__ lists names the package does not define: {missing}"


def test_all_is_sorted(exports):
    for package, e in exports.items():
        names = e["all"]
        assert names == sorted(names, key=_isort_key), package
        assert len(set(names)) == len(names), package


def _loaded_after(statement: str) -> list[str]:
    code = f"import sys\n{statement}\nprint(','.join(m for m in {HEAVY!r} if m in sys.modules))"
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True
    ).stdout
    return [m for m in out.strip().split(",") if m]


def test_import_handmodel_is_light():
    assert _loaded_after("import handmodel") == []


def test_exceptions_need_no_import():
    assert _loaded_after("import handmodel as hm; hm.InputError, hm.URDFError") == []


def test_sensing_loads_scipy_on_first_use():
    """Importing the sensing chain costs no scipy; a quaternion conversion loads it."""
    loaded = _loaded_after("import handmodel.sensing")
    assert "scipy" not in loaded and "pinocchio" not in loaded
    loaded = _loaded_after(
        "from handmodel.sensing import quaternion; quaternion.quat_log([1.0, 0.0, 0.0, 0.0])"
    )
    assert "scipy" in loaded
