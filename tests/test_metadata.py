"""Project metadata a user relies on: version, license, changelog, citation file."""

from __future__ import annotations

import re
import sys
from importlib import metadata
from pathlib import Path

import pytest

import handmodel

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

REPO = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def project() -> dict:
    return tomllib.loads((REPO / "pyproject.toml").read_text(encoding="utf-8"))["project"]


def test_version_is_the_installed_distributions(project):
    assert handmodel.__version__ == metadata.version("handmodel") == project["version"]


def test_version_falls_back_when_not_installed(monkeypatch):
    def missing(name):
        raise metadata.PackageNotFoundError(name)

    monkeypatch.setattr(metadata, "version", missing)
    assert handmodel._installed_version() == "0+unknown"


def test_license_file_is_bsd3_and_declared(project):
    text = (REPO / "LICENSE").read_text(encoding="utf-8")
    assert text.startswith("BSD 3-Clause License")
    assert "handmodel developers" in text
    assert "Neither the name of the copyright holder" in text  # the third clause
    assert project["license"] == "BSD-3-Clause"
    assert project["license-files"] == ["LICENSE"]
    meta = metadata.metadata("handmodel")
    assert meta["License-Expression"] == "BSD-3-Clause"
    assert "LICENSE" in (meta.get_all("License-File") or [])


def test_classifiers_cover_every_supported_python(project):
    classifiers = set(project["classifiers"])
    assert {"Operating System :: OS Independent", "Typing :: Typed"} <= classifiers
    low = int(re.fullmatch(r">=3\.(\d+)", project["requires-python"]).group(1))
    versions = {int(c.rsplit(".", 1)[1]) for c in classifiers if re.search(r":: 3\.\d+$", c)}
    assert min(versions) == low
    assert versions == set(range(low, max(versions) + 1))
    assert (REPO / "handmodel" / "py.typed").is_file()


def test_changelog_has_unreleased_and_the_current_version(project):
    text = (REPO / "CHANGELOG.md").read_text(encoding="utf-8")
    headings = re.findall(r"^## \[([^\]]+)\]", text, re.M)
    assert headings[0] == "Unreleased"
    assert project["version"] in headings
    for h in headings[1:]:
        assert re.search(rf"^## \[{re.escape(h)}\] - \d{{4}}-\d{{2}}-\d{{2}}$", text, re.M), h


def test_citation_file_names_the_software_and_the_paper(project):
    yaml = pytest.importorskip("yaml")
    cff = yaml.safe_load((REPO / "CITATION.cff").read_text(encoding="utf-8"))
    assert cff["cff-version"] == "1.2.0"
    assert cff["type"] == "software"
    assert cff["version"] == project["version"]
    assert cff["license"] == project["license"]
    assert cff["authors"]
    paper = cff["preferred-citation"]
    assert paper["type"] == "article" and paper["authors"]
    title = " ".join(paper["title"].split())
    assert title in (REPO / "README.md").read_text(encoding="utf-8").replace("\n", " ")
