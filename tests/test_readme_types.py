"""The README's ``python`` blocks type-check against the package's annotations.

Each ``## `` section's blocks become one module, after the Quickstart's (every later
section continues from its names, as ``tests/test_readme.py`` runs them), and mypy checks
them all in one run with the project's settings (``pyproject.toml``) and the lint's cache
(``.mypy_cache``). A README script rebinds a name to another type freely (``est``: an
estimator, then a hand estimate), so each module allows redefinition. Sections whose code is
correct at run time but need a narrowing a typed caller would write are listed with the
reason and the only errors they may have (:data:`UNTYPED`).
"""

from __future__ import annotations

import ast
import re
import subprocess
import sys
from pathlib import Path

import pytest
from test_readme import SECTIONS

REPO = Path(__file__).resolve().parents[1]
QUICK_KEY = ("README.md", "Quickstart")

#: Sections that run but do not type-check: why (a typed caller narrows first), and a
#: pattern every one of their errors matches (any other error fails the test).
UNTYPED = {
    ("README.md", "Beyond the paper"): (
        "Estimate.details is the union of every method's details; res.details.tangential "
        "needs isinstance(res.details, RelaxedDetails) (PosteriorDetails for auto)",
        r'Item "\w+" of "PinvDetails \| RelaxedDetails \| ResultantDetails \| '
        r'(SharedDetails \| )?None" has no attribute '
        r'"(tangential|location|levels|probability|interval)"',
    ),
    ("README.md", "Bring your own hand"): (
        "Estimate.force_range is None unless the estimate is underdetermined; "
        "res.force_range[:, 1] needs a check that it is not None",
        r'Value of type "ndarray\[tuple\[Any, \.\.\.\], dtype\[Any\]\] \| None" is not '
        r"indexable",
    ),
    ("README.md", "From a recorded log to forces"): (
        "ModelFile.elastic_params is None for a file without [elastic]; el['R'] needs a "
        "check that it is not None",
        r'Value of type "Mapping\[str, Any\] \| None" is not indexable',
    ),
}


#: A script may rebind a name to another type; set in the file, so that the package is
#: checked with the lint's options and its cache in .mypy_cache is reused.
HEADER = "# mypy: allow-redefinition\n"


def _mypy(*files: str) -> subprocess.CompletedProcess:
    """mypy with the project's settings and the lint's cache, run in the checkout (the
    package is found from it, as in ``make lint``)."""
    return subprocess.run(
        [
            sys.executable,
            "-m",
            "mypy",
            "--config-file",
            str(REPO / "pyproject.toml"),
            "--cache-dir",
            str(REPO / ".mypy_cache"),
            "--no-error-summary",
            "--hide-error-context",
            *files,
        ],
        cwd=REPO,
        capture_output=True,
        text=True,
        timeout=600,
    )


def _python(key) -> str:
    return "".join(b.code for b in SECTIONS[key] if b.lang == "python" and not b.not_run)


KEYS = [key for key in SECTIONS if _python(key)]


def _module(key) -> str:
    """A module name for a section: ``readme_<file>_<section>``."""
    return "readme_" + re.sub(r"\W+", "_", f"{Path(key[0]).stem}_{key[1]}").strip("_").lower()


@pytest.fixture(scope="module")
def mypy_errors(tmp_path_factory) -> dict[str, list[str]]:
    """``{module: [error lines]}`` of one mypy run over every section's module."""
    pytest.importorskip("mypy", reason="mypy is in the [test] extra")
    folder = tmp_path_factory.mktemp("readme_types")
    quick = _python(QUICK_KEY)
    files = []
    for key in KEYS:
        code = _python(key) if key == QUICK_KEY else quick + _python(key)
        path = folder / f"{_module(key)}.py"
        path.write_text(f"{HEADER}# {key[0]}, section {key[1]!r}\n{code}", encoding="utf-8")
        files.append(str(path))
    run = _mypy(*files)
    if run.returncode not in (0, 1) or run.stderr.strip():
        pytest.fail(f"mypy did not run (status {run.returncode}):\n{run.stderr}{run.stdout}")
    errors: dict[str, list[str]] = {}
    for line in run.stdout.splitlines():
        m = re.match(r"(.+?\.py):\d+: error: ", line)
        if m:
            errors.setdefault(Path(m.group(1)).stem, []).append(line)
    return errors


def test_the_quickstart_and_the_whole_hand_section_are_checked():
    assert QUICK_KEY in KEYS
    hand = ("README.md", "Bring your own hand")
    assert hand in KEYS and "LinearSpring([" in _python(hand)
    assert set(UNTYPED) <= set(KEYS), "an UNTYPED section is gone: drop its entry"


@pytest.mark.parametrize("key", KEYS, ids=[f"{r}::{s}" for r, s in KEYS])
def test_section_type_checks(key, mypy_errors):
    errors = mypy_errors.get(_module(key), [])
    if key not in UNTYPED:
        assert not errors, "\n".join(errors)
        return
    why, pattern = UNTYPED[key]
    assert errors, f"{key} type-checks now: drop its UNTYPED entry ({why})"
    other = [e for e in errors if not re.search(pattern, e)]
    assert not other, "\n".join(other)


#: The value types' constructors take array-likes and their fields read back as arrays.
VALUE_TYPES = """\
import handmodel as hm
from handmodel.estimation.uncertainty import Noise
from handmodel.model.hand_spec import HandSpec
from handmodel.sim import Loads

spring = hm.LinearSpring([0.05] * 3, q0=0.1)
ligament = hm.SoftHandLigament(k=[1.0, 2.0], P=0.0, R=0.01, beta=(0.1, 0.2))
transmission = hm.Transmission([0.004, 0.004])
contact = hm.Contact("link", [0.0, 0.0, 0.0], (0, 1, 0))
coupling = hm.Coupling(["a", "b"], ["a"], [[1.0], [1.0]], [0.0, 0.0])
loads = Loads([[[0.0, 0.0, 1.0]]], [[[0.0, 0.0, 0.0]]], 0.0, 0.0)
noise = Noise(q=0.004, f=0.1, parameters={"k": 10.0})
spec = HandSpec(roles={"j": ("m", 1.0, 0.0)}, inputs=["x"])
reveal_type(spring.k)
reveal_type(ligament.beta)
reveal_type(transmission.r)
reveal_type(contact.point)
reveal_type(coupling.S)
reveal_type(loads.moment)
reveal_type(noise.q)
"""


def test_value_types_take_array_likes_and_store_arrays(tmp_path):
    pytest.importorskip("mypy", reason="mypy is in the [test] extra")
    path = tmp_path / "value_types.py"
    path.write_text(VALUE_TYPES, encoding="utf-8")
    run = _mypy(str(path))
    assert run.returncode == 0, run.stdout + run.stderr
    revealed = re.findall(r'Revealed type is "([^"]+)"', run.stdout)
    assert len(revealed) == VALUE_TYPES.count("reveal_type("), run.stdout
    assert all(t.startswith("numpy.ndarray[") for t in revealed), revealed


def test_a_type_error_in_a_block_is_caught(tmp_path):
    """The check can fail: a mistyped call of the README's kind is reported."""
    pytest.importorskip("mypy", reason="mypy is in the [test] extra")
    path = tmp_path / "readme_bad.py"
    path.write_text(
        f"{HEADER}import handmodel as hm\nhm.LinearSpring([0.05, 0.05], q0=None)\n",
        encoding="utf-8",
    )
    run = _mypy(str(path))
    assert run.returncode == 1, run.stdout + run.stderr
    assert 'Argument "q0" to "LinearSpring"' in run.stdout, run.stdout


def test_every_lazy_name_has_its_type_for_checkers():
    """``handmodel.X`` has X's own type only when ``__init__`` imports it under
    ``TYPE_CHECKING``; otherwise a checker sees the module ``__getattr__``'s ``Any``."""
    import handmodel

    tree = ast.parse((REPO / "handmodel" / "__init__.py").read_text(encoding="utf-8"))
    typed = set()
    for node in tree.body:
        if isinstance(node, ast.If) and getattr(node.test, "id", "") == "TYPE_CHECKING":
            for stmt in ast.walk(node):
                if isinstance(stmt, ast.ImportFrom):
                    typed |= {a.asname or a.name for a in stmt.names}
    missing = sorted(set(handmodel._LAZY) - typed)
    assert not missing, f"import these under TYPE_CHECKING in handmodel/__init__.py: {missing}"
