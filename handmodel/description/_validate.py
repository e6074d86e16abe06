"""Checks of a URDF's XML before any parser or Pinocchio sees it.

Everything here reads the lxml tree only and raises :class:`~handmodel.exceptions.URDFError`
naming the element (the link or joint, the tag) and the attribute at fault: sizes against
:class:`~handmodel.description.limits.URDFLimits`, unique names, the kinematic tree (one
parent per link, one root, every link reachable from it: no cycle), and every number the
model uses (finite, in range, as many as the tag needs). Pinocchio, given a cycle, can
crash the process; given NaN, it reports only "not a valid URDF model"; given a negative
or NaN mass, it builds a model that silently gives wrong forces.
"""

from __future__ import annotations

import math

from ..exceptions import URDFError
from .limits import URDFLimits

_ORIGIN_PARENTS = ("joint", "visual", "collision", "inertial")
_MIMIC_NUMBERS = ("multiplier", "offset")
_LIMIT_NUMBERS = ("lower", "upper", "effort", "velocity")
_INERTIA = ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")


def check(root, label: str, limits: URDFLimits) -> None:
    """Every check of this module on the ``<robot>`` element ``root``.

    Raises:
        URDFError: The first defect found, naming the element, the attribute and the fix.
    """
    links = root.findall("link")
    joints = root.findall("joint")
    _check_counts(links, joints, label, limits)
    link_names = _unique_names(links, "link", label)
    _unique_names(joints, "joint", label)
    _check_tree(joints, link_names, label, limits)
    for e in links:
        _check_link(e, label, limits)
    for e in joints:
        _check_joint(e, label, limits)


# ---------------------------------------------------------------------- structure
def _check_counts(links, joints, label: str, limits: URDFLimits) -> None:
    for what, items, bound, key in (
        ("links", links, limits.max_links, "max_links"),
        ("joints", joints, limits.max_joints, "max_joints"),
    ):
        if len(items) > bound:
            raise URDFError(
                f"the file has {len(items)} {what}, more than the limit of {bound}; pass "
                f"limits=URDFLimits({key}=...) to load a larger model",
                label,
            )


def _unique_names(elements, tag: str, label: str) -> list[str]:
    names: list[str] = []
    seen: set[str] = set()
    for k, e in enumerate(elements):
        name = e.get("name")
        if not name:
            raise URDFError(
                f"<{tag}> number {k + 1} has no name attribute; give every <{tag}> a unique name",
                label,
            )
        if name in seen:
            raise URDFError(
                f"two <{tag}> elements are named {name!r}; rename one (names must be unique)",
                label,
            )
        seen.add(name)
        names.append(name)
    return names


def _link_of(joint, tag: str) -> str | None:
    el = joint.find(tag)
    return None if el is None else el.get("link")


def _check_tree(joints, link_names: list[str], label: str, limits: URDFLimits) -> None:
    """One parent per link, exactly one root, every link reachable from it (no cycle), no
    path from the root longer than ``limits.max_depth`` joints."""
    known = set(link_names)
    parent_of: dict[str, tuple[str, str]] = {}  # child link -> (joint, parent link)
    children: dict[str, list[str]] = {name: [] for name in link_names}
    for e in joints:
        jname = e.get("name")
        ends: dict[str, str] = {}
        for tag in ("parent", "child"):
            lk = _link_of(e, tag)
            if lk is None or lk not in known:
                raise URDFError(
                    f"joint {jname!r} names {tag} link {lk!r}, which the file does not define",
                    label,
                )
            ends[tag] = lk
        parent, child = ends["parent"], ends["child"]
        if parent == child:
            raise URDFError(
                f"joint {jname!r} has link {child!r} as both parent and child; a joint "
                "connects two different links",
                label,
            )
        if child in parent_of:
            other, other_parent = parent_of[child]
            raise URDFError(
                f"link {child!r} has two parents: joint {other!r} (from {other_parent!r}) "
                f"and joint {jname!r} (from {parent!r}); a URDF is a tree, remove one of "
                "the joints",
                label,
            )
        parent_of[child] = (jname, parent)
        children[parent].append(child)
    roots = [name for name in link_names if name not in parent_of]
    if len(roots) != 1:
        shown = roots if roots else "none (every link is some joint's child: a cycle)"
        raise URDFError(
            "a URDF needs exactly one root link (a link that is no joint's child); "
            f"found {len(roots)}: {shown}",
            label,
        )
    depth = {roots[0]: 0}
    stack = [roots[0]]
    while stack:  # iterative: a long chain must not exhaust Python's recursion
        link = stack.pop()
        for child in children[link]:
            depth[child] = depth[link] + 1
            if depth[child] > limits.max_depth:
                raise URDFError(
                    f"link {child!r} is {depth[child]} joints below the root, deeper than "
                    f"the limit of {limits.max_depth}; pass limits=URDFLimits(max_depth=...) "
                    "to load a deeper model",
                    label,
                )
            stack.append(child)
    unreached = [name for name in link_names if name not in depth]
    if unreached:
        cycle = _cycle(unreached[0], parent_of)
        raise URDFError(
            f"the joints {', '.join(repr(j) for j in cycle)} form a cycle (links "
            f"{', '.join(repr(lk) for lk in unreached)} cannot be reached from the root "
            f"{roots[0]!r}); a URDF is a tree, remove one of those joints",
            label,
        )


def _cycle(start: str, parent_of: dict[str, tuple[str, str]]) -> list[str]:
    """The joints of the cycle reached by walking up from ``start``."""
    seen: list[str] = []
    link = start
    while link not in seen:
        seen.append(link)
        link = parent_of[link][1]
    loop = seen[seen.index(link) :]
    return [parent_of[lk][0] for lk in reversed(loop)]


# ---------------------------------------------------------------------- numbers
def _numbers(el, attr: str, what: str, count: tuple[int, ...], label: str) -> list[float]:
    """The attribute's whitespace-separated numbers, finite, as many as ``count`` allows."""
    raw = el.get(attr)
    parts = raw.split()
    try:
        values = [float(p) for p in parts]
    except ValueError:
        values = None
    if values is None or len(values) not in count or not all(math.isfinite(v) for v in values):
        n = " or ".join(str(c) for c in count)
        raise URDFError(
            f"{what} <{el.tag} {attr}={raw!r}>: {attr} must be {n} finite number"
            f"{'s' if count != (1,) else ''}; fix it in the file",
            label,
        )
    return values


def _bounded(values, bound: float, el, attr: str, what: str, unit: str, label: str) -> None:
    if any(abs(v) > bound for v in values):
        key = "max_angle" if unit == "rad" else "max_length"
        raise URDFError(
            f"{what} <{el.tag} {attr}={el.get(attr)!r}>: beyond the limit of {bound:g} "
            f"{unit}; fix it in the file, or pass limits=URDFLimits({key}=...)",
            label,
        )


def _check_origin(parent, what: str, label: str, limits: URDFLimits) -> None:
    el = parent.find("origin")
    if el is None:
        return
    if el.get("xyz") is not None:
        xyz = _numbers(el, "xyz", what, (3,), label)
        _bounded(xyz, limits.max_length, el, "xyz", what, "m", label)
    if el.get("rpy") is not None:
        rpy = _numbers(el, "rpy", what, (3,), label)
        _bounded(rpy, limits.max_angle, el, "rpy", what, "rad", label)


def _nonnegative(values, el, attr: str, what: str, label: str) -> None:
    if any(v < 0 for v in values):
        raise URDFError(
            f"{what} <{el.tag} {attr}={el.get(attr)!r}>: {attr} must not be negative; fix it "
            "in the file",
            label,
        )


def _check_link(link, label: str, limits: URDFLimits) -> None:
    name = link.get("name")
    inertial = link.find("inertial")
    if inertial is not None:
        what = f"link {name!r} <inertial>"
        _check_origin(inertial, what, label, limits)
        mass = inertial.find("mass")
        if mass is not None:
            if mass.get("value") is None:
                raise URDFError(f"{what} <mass> has no value attribute; give it [kg]", label)
            _nonnegative(_numbers(mass, "value", what, (1,), label), mass, "value", what, label)
        inertia = inertial.find("inertia")
        if inertia is not None:
            for attr in _INERTIA:
                if inertia.get(attr) is not None:
                    _numbers(inertia, attr, what, (1,), label)
    for tag in ("visual", "collision"):
        for k, el in enumerate(link.findall(tag)):
            what = f"link {name!r} <{tag}> number {k + 1}"
            _check_origin(el, what, label, limits)
            geometry = el.find("geometry")
            if geometry is not None:
                _check_geometry(geometry, what, label, limits)


def _check_geometry(geometry, what: str, label: str, limits: URDFLimits) -> None:
    shapes = {"box": ("size", (3,)), "cylinder": ("radius", (1,)), "sphere": ("radius", (1,))}
    for tag, (first, count) in shapes.items():
        el = geometry.find(tag)
        if el is None:
            continue
        attrs = (first, "length") if tag == "cylinder" else (first,)
        for attr in attrs:
            if el.get(attr) is None:
                raise URDFError(f"{what} <{tag}> has no {attr} attribute; give it [m]", label)
            values = _numbers(el, attr, what, count, label)
            _nonnegative(values, el, attr, what, label)
            _bounded(values, limits.max_length, el, attr, what, "m", label)
    mesh = geometry.find("mesh")
    if mesh is not None:
        if not mesh.get("filename"):
            raise URDFError(f"{what} <mesh> has no filename; give the mesh file", label)
        if mesh.get("scale") is not None:
            scale = _numbers(mesh, "scale", what, (1, 3), label)
            _bounded(scale, limits.max_length, mesh, "scale", what, "m", label)


def _check_joint(joint, label: str, limits: URDFLimits) -> None:
    name = joint.get("name")
    what = f"joint {name!r}"
    _check_origin(joint, what, label, limits)
    axis = joint.find("axis")
    if axis is not None and axis.get("xyz") is not None:
        xyz = _numbers(axis, "xyz", what, (3,), label)
        if not math.isfinite(math.fsum(v * v for v in xyz)):
            raise URDFError(
                f"{what} <axis xyz={axis.get('xyz')!r}>: its length overflows; write the axis "
                "as a unit vector",
                label,
            )
    limit = joint.find("limit")
    if limit is not None:
        for attr in _LIMIT_NUMBERS:
            if limit.get(attr) is not None:
                _numbers(limit, attr, what, (1,), label)
    dynamics = joint.find("dynamics")
    if dynamics is not None:
        for attr in ("damping", "friction"):
            if dynamics.get(attr) is not None:
                _numbers(dynamics, attr, what, (1,), label)
    mimic = joint.find("mimic")
    if mimic is not None:
        # (the joint it names is checked with the couplings, which list the valid ones)
        for attr in _MIMIC_NUMBERS:
            if mimic.get(attr) is not None:
                _numbers(mimic, attr, what, (1,), label)
