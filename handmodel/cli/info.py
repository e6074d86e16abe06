"""The ``info`` sub-command: the finger(s), couplings, phalanges and contacts of a file."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..exceptions import FingerError, HandModelError, ParameterError


def register(sub) -> None:
    """Add ``info`` to ``sub``."""
    p = sub.add_parser(
        "info",
        help="list the finger(s), couplings, phalanges and contacts of a URDF or model file",
    )
    p.add_argument("path", help="a .urdf file or a model file (.toml)")
    p.add_argument(
        "--package-dir",
        action="append",
        default=[],
        help="folder for package:// paths (meshes); repeatable",
    )
    p.set_defaults(func=run)


# ---------------------------------------------------------------------- text
def describe(finger) -> str:
    """A plain-text description of a finger."""
    lines = [f"finger {finger.name!r}: {finger.n} coordinate(s), {finger.m} phalanges"]
    lines.append("  coordinates [rad]: " + ", ".join(finger.coordinate_names))
    sign = "positive" if finger.closing.sign > 0 else "negative"
    lines.append(
        f"  closes toward {sign} angles (closing {finger.closing}; override with closing=)"
    )
    lines += _coupling_lines(finger.coupling)
    lines.append("  phalanges (link frame; length [m], mass [kg]):")
    for p, c, mass in zip(finger.phalanx_info, finger.contacts, finger.masses):
        lines.append(f"    {p.link}: joint {p.joint}, length {p.length:.6g}, mass {mass:.4g}")
        lines.append(
            f"      contact point {np.round(c.point, 6).tolist()} [m], direction "
            f"{np.round(c.direction, 6).tolist()}"
        )
    for j, v in finger.held.items():
        lines.append(f"  held {j} = {v:.4g} [rad]: {finger.held_reasons.get(j, 'held')}")
    backend = finger.backend.name
    if backend == "planar":
        lines.append(
            f"  backend: planar (axis tolerance {finger.backend.axis_tolerance:.2g} rad, "
            f"admits {finger.backend.admitted:.2g} m against Pinocchio)"
        )
    else:
        lines.append(f"  backend: {backend} ({finger.planar_reason})")
    lo, hi = finger.lower, finger.upper
    lines.append(
        "  limits [rad]: "
        + ", ".join(f"{n}: [{a:.4g}, {b:.4g}]" for n, a, b in zip(finger.coordinate_names, lo, hi))
    )
    return "\n".join(lines)


def _coupling_lines(cp) -> list[str]:
    """``q_full = S q + c``, one line per moving joint, the held ones counted."""
    lines = ["  coupling q_full = S q + c:"]
    held = 0
    for i, j in enumerate(cp.joint_names):
        row = cp.S[i]
        nz = np.flatnonzero(np.abs(row) > 0)
        if len(nz) == 0:
            held += 1
            continue
        terms = " + ".join(f"{row[k]:.6g} * {cp.coordinate_names[k]}" for k in nz)
        off = f" + {cp.c[i]:.6g}" if cp.c[i] else ""
        lines.append(f"    {j} = {terms}{off}")
    if held:
        lines.append(f"    ({held} other model joint(s) held fixed)")
    return lines


def _print_held(hand) -> None:
    if hand.locked:
        print("held joints [rad], and why:")
        reasons = getattr(hand, "held_reasons", {})
        for j, v in hand.locked.items():
            print(f"  {j} = {v:.4g}: {reasons.get(j, 'held')}")


def _print_shared(hand) -> None:
    for link, joint in getattr(hand, "linkages", {}).items():
        print(
            f"linkage bar {link} ({joint}): a passive link of a closed-chain linkage, "
            "not a finger (it follows the finger's first joint, nothing below it)"
        )
    for c, names in getattr(hand, "shared", {}).items():
        print(
            f"shared coordinate {c}: moves fingers {', '.join(names)} (one motor across "
            "fingers: its balance involves all their contacts; estimate them together "
            "with SharedHandEstimator)"
        )


# ---------------------------------------------------------------------- model files
def _terms_lines(model, target) -> dict[str, list[str]]:
    """Each finger's transmission, motor and elastic lines (a hand's split per finger)."""
    from ..modelfile.hand_terms import split_elastic, split_transmission

    names = list(target.fingers)
    if target.hand is None:
        r = {names[0]: model.r}
        el = {names[0]: model.elastic_params}
    else:
        r = split_transmission(model, target.hand) if model.r is not None else {}
        el = split_elastic(model, target.hand) if model.elastic_params else {}
    out = {}
    for k in names:
        lines = [f"  transmission r [m]: {list(r[k]) if r.get(k) else '(none)'}"]
        lines.append(f"  motor alpha [N/A]: {model.alpha if model.alpha else '(none)'}")
        if el.get(k):
            lines.append(f"  elastic: {dict(el[k])}")
        out[k] = lines
    return out


def _info_model(path: Path) -> int:
    """``info`` for a model file, a finger's or a hand's (``[hand]`` table)."""
    from ._target import load_target

    target = load_target(str(path))
    model = target.model
    hand = target.hand
    if hand is None:
        print(f"model file {path}: URDF {model.urdf}")
    else:
        print(
            f"model file {path}: URDF {model.urdf}, a hand with {len(hand.fingers)} "
            f"finger(s) leaving {list(hand.palms)}"
        )
        _print_held(hand)
        _print_shared(hand)
        if hand.inputs:
            held = ", ".join(f"{j} = {v:.4g}" for j, v in hand.inputs.items())
            print("input joints [rad]: " + held)
        if model.masses:
            print(f"masses replaced [kg]: {len(model.masses)} link(s)")
    terms = _terms_lines(model, target)
    for k, f in target.fingers.items():
        print(describe(f))
        print("\n".join(terms[k]))
    return 0


# ---------------------------------------------------------------------- URDF files
def _hand_fingers(robot, path):
    """The fingers of a hand URDF (``None`` if it cannot be read as a hand)."""
    try:
        from ..model.hand import Hand

        hand = Hand.from_description(robot)
    except (ImportError, HandModelError):
        return None
    print(f"URDF {path}: a hand with {len(hand.fingers)} finger(s) leaving {list(hand.palms)}")
    _print_held(hand)
    _print_shared(hand)
    return list(hand.fingers.values())


def _chain_fingers(robot, path):
    """Every serial chain leaving a palm, as a finger where it is one."""
    from ..description.tree import find_fingers
    from ..model.finger import Finger

    chains = [chain for _palm, chain in find_fingers(robot, ())[1]]
    print(f"URDF {path}: {len(chains)} serial chain(s) from {robot.root_link!r}")
    fingers = []
    for c in chains:
        try:
            fingers.append(Finger.from_description(robot, chain=c, name=c[-1]))
        except HandModelError as e:
            print(f"chain ending at {c[-1]!r} ({len(c)} joints): not a finger: {e}")
    return fingers


def _info_urdf(path: Path, package_dirs) -> int:
    from ..description import urdf as _urdf
    from ..model.finger import Finger

    robot = _urdf.load(path, package_dirs or None)
    try:
        fingers = [Finger.from_description(robot, name=robot.urdf.robot.name)]
        print(f"URDF {path}: one finger")
    except FingerError:
        fingers = _hand_fingers(robot, path)
    if fingers is None:
        fingers = _chain_fingers(robot, path)
    for f in fingers:
        print(describe(f))
    if not fingers:
        raise ParameterError(f"{path}: no planar finger found")
    return 0


def run(args) -> int:
    """Describe the file's finger(s); returns the exit code."""
    from ._target import check_model_path

    path = Path(args.path)
    check_model_path(path)
    if path.suffix.lower() == ".toml":
        return _info_model(path)
    return _info_urdf(path, args.package_dir)
