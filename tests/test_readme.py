"""Every ``python`` and ``sh`` block of the READMEs runs as written.

The blocks of one ``## `` section run in document order, in a temporary copy of the
checkout (top-level entries linked, ``out/`` and anything else a block writes created
there), so that a block can use a file an earlier block of its section wrote:

* ``python`` blocks share one namespace per section; every section after the
  Quickstart starts from the Quickstart's namespace (``finger``, ``params``, ``est``,
  ``q``, ``res``), as the README says;
* ``sh`` blocks run through ``bash -e -o pipefail`` with the test's virtual environment
  as ``.venv`` and its ``bin/`` first on ``PATH`` (what ``source .venv/bin/activate``
  does).

A block is skipped only when an HTML comment ``<!-- not run: reason -->`` stands just
above it, or when it uses ``../shared`` and that folder is absent beside the checkout.
A long block (a benchmark) is marked ``<!-- quick test: ARGS -->``: its commands run with
``ARGS`` appended (argparse takes the last value of an option), the rest as written.
"""

from __future__ import annotations

import contextlib
import io
import os
import re
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
SHARED = REPO.parent / "shared"
READMES = ("README.md", "examples/README.md")
RUN = ("python", "sh")
FENCE = re.compile(r"^```([\w+-]*)[^\n]*\n(.*?)^```[ \t]*$", re.M | re.S)
NOT_RUN = re.compile(r"<!--\s*not run:\s*((?:(?!-->).)+?)\s*-->\s*\Z", re.S)
QUICK = re.compile(r"<!--\s*quick test:\s*((?:(?!-->).)+?)\s*-->\s*\Z", re.S)
SH_TIMEOUT = 300  # [s] per block; the slowest (the MuJoCo grasps) takes about 20 s


@dataclass(frozen=True)
class Block:
    """One fenced code block of a README."""

    readme: str
    section: str
    line: int  # 1-based line of the opening fence
    lang: str
    code: str
    not_run: str  # the reason given in <!-- not run: ... -->, "" if it runs
    quick: str  # arguments of <!-- quick test: ... -->, appended to each command

    @property
    def where(self) -> str:
        return f"{self.readme}:{self.line} ({self.section})"


def blocks(readme: str) -> list[Block]:
    """The fenced blocks of a README with their ``## `` section, in order."""
    text = (REPO / readme).read_text(encoding="utf-8")
    out = []
    for m in FENCE.finditer(text):
        before = text[: m.start()]
        heads = re.findall(r"^## (.+)$", before, re.M)
        reason = NOT_RUN.search(before)
        quick = QUICK.search(before)
        out.append(
            Block(
                readme=readme,
                section=heads[-1].strip() if heads else "(top)",
                line=before.count("\n") + 1,
                lang=m.group(1),
                code=m.group(2),
                not_run=reason.group(1) if reason else "",
                quick=quick.group(1) if quick else "",
            )
        )
    return out


ALL = [b for r in READMES for b in blocks(r)]
SECTIONS: dict[tuple[str, str], list[Block]] = {}
for _b in ALL:
    if _b.lang in RUN:
        SECTIONS.setdefault((_b.readme, _b.section), []).append(_b)
QUICKSTART = SECTIONS[("README.md", "Quickstart")]


def test_the_readmes_have_runnable_blocks_and_few_exemptions():
    runnable = [b for b in ALL if b.lang in RUN]
    assert len(runnable) >= 10
    exempt = [b for b in runnable if b.not_run]
    assert len(exempt) <= 2, [b.where for b in exempt]
    for b in exempt:  # the reason says why, in words
        assert len(b.not_run.split()) >= 4, b.where


def test_fences_are_closed_and_tagged():
    for readme in READMES:
        text = (REPO / readme).read_text(encoding="utf-8")
        fences = re.findall(r"^```", text, re.M)
        assert len(fences) % 2 == 0, f"{readme}: an unclosed ``` fence"
        assert len(fences) == 2 * len(blocks(readme)), f"{readme}: a fence the parser missed"


@pytest.fixture
def checkout(tmp_path: Path) -> Path:
    """A copy of the checkout to run blocks in: top-level entries linked, ``.venv`` the
    test's own environment, ``../shared`` linked when it exists."""
    root = tmp_path / REPO.name
    root.mkdir()
    for entry in REPO.iterdir():
        if entry.name in {".git", ".venv", "out", "dist", "build"}:
            continue
        (root / entry.name).symlink_to(entry, target_is_directory=entry.is_dir())
    (root / ".venv").symlink_to(Path(sys.prefix), target_is_directory=True)
    if SHARED.is_dir():
        (tmp_path / "shared").symlink_to(SHARED, target_is_directory=True)
    return root


def _exec(block: Block, namespace: dict) -> None:
    code = compile(block.code, block.where, "exec")
    with contextlib.redirect_stdout(io.StringIO()):
        exec(code, namespace)


def with_args(code: str, args: str) -> str:
    """``code`` with ``args`` appended to each command (before its comment)."""
    out = []
    for line in code.splitlines():
        body, comment = re.match(r"(.*?)(\s+#.*)?$", line).groups()
        if args and body.strip() and not body.lstrip().startswith("#") and not body.endswith("\\"):
            body = f"{body} {args}"
        out.append(body + (comment or ""))
    return "\n".join(out) + "\n"


def test_with_args_appends_to_each_command_before_its_comment():
    code = "a --x 1  # one\nb \\\n  --y 2\n# note\n"
    assert with_args(code, "--q") == "a --x 1 --q  # one\nb \\\n  --y 2 --q\n# note\n"


def _bash(block: Block, cwd: Path) -> None:
    env = dict(os.environ)
    env["PATH"] = f"{cwd / '.venv' / 'bin'}{os.pathsep}{env.get('PATH', '')}"
    env["VIRTUAL_ENV"] = str(cwd / ".venv")
    env["MPLBACKEND"] = "Agg"
    try:
        run = subprocess.run(
            ["bash", "-e", "-o", "pipefail", "-c", with_args(block.code, block.quick)],
            cwd=cwd,
            env=env,
            capture_output=True,
            text=True,
            timeout=SH_TIMEOUT,
            stdin=subprocess.DEVNULL,
        )
    except subprocess.TimeoutExpired as e:
        pytest.fail(f"{block.where}: sh block still running after {SH_TIMEOUT} s\n{e.stdout}")
    if run.returncode != 0:
        pytest.fail(
            f"{block.where}: sh block exited {run.returncode}\n"
            f"--- stdout\n{run.stdout[-3000:]}\n--- stderr\n{run.stderr[-3000:]}"
        )


@pytest.mark.parametrize("key", list(SECTIONS), ids=[f"{r}::{s}" for r, s in SECTIONS])
def test_section_runs_as_written(key, checkout, monkeypatch):
    section = SECTIONS[key]
    if all(b.not_run for b in section):
        pytest.skip(f"not run: {'; '.join(b.not_run for b in section)}")
    needs_shared = [b for b in section if "../shared" in b.code and not b.not_run]
    if needs_shared and not SHARED.is_dir():
        pytest.skip(f"{needs_shared[0].where} needs {SHARED}, absent")
    monkeypatch.chdir(checkout)
    monkeypatch.setenv("MPLBACKEND", "Agg")
    namespace: dict = {"__name__": "__readme__"}
    if key != ("README.md", "Quickstart") and any(b.lang == "python" for b in section):
        for b in QUICKSTART:  # later sections continue from the Quickstart
            _exec(b, namespace)
    for b in section:
        if b.not_run:
            continue
        if b.lang == "python":
            _exec(b, namespace)
        else:
            _bash(b, checkout)
