"""Names for a hand's fingers, read from the file (see :func:`finger_names`)."""

from __future__ import annotations

import re
from collections.abc import Sequence

from . import urdf as _urdf


def _common_prefix(names: Sequence[str]) -> str:
    names = list(names)
    prefix = names[0] if names else ""
    for other in names[1:]:
        k = 0
        while k < min(len(prefix), len(other)) and prefix[k] == other[k]:
            k += 1
        prefix = prefix[:k]
    cut = prefix.rfind("_")
    return prefix[: cut + 1] if cut >= 0 else ""


#: Finger words read from joint and link names, whole tokens (case-insensitive), and the
#: name each gives: anatomical names, the Shadow hand's two-letter prefixes (``ff``
#: first/index, ``mf``, ``rf``, ``lf``, ``th``, also ``ffj3``, ``ffknuckle``, ...),
#: and the sides of a two-finger gripper.
FINGER_WORDS: dict[str, str] = {
    "thumb": "thumb",
    "index": "index",
    "middle": "middle",
    "ring": "ring",
    "little": "little",
    "pinky": "little",
    "pinkie": "little",
    "th": "thumb",
    "ff": "index",
    "mf": "middle",
    "rf": "ring",
    "lf": "little",
    "left": "left",
    "right": "right",
}
_SHADOW = re.compile(
    r"(th|ff|mf|rf|lf)(j\d+|knuckle|proximal|middle|distal|tip|base|hub|metacarpal)"
)
_TOKEN = re.compile(r"[a-z]+|\d+")


def _tokens(name: str) -> list[str]:
    """Lower-case tokens of a name: split at separators and at case and digit changes
    (``rh_FFJ3`` -> ``rh``, ``ffj3``; ``mcp_joint_2`` -> ``mcp``, ``joint``, ``2``)."""
    out = []
    for part in re.split(r"[^A-Za-z0-9]+", name):
        low = part.lower()
        if _SHADOW.fullmatch(low):
            out.append(low)
        else:
            out.extend(_TOKEN.findall(re.sub(r"(?<=[a-z])(?=[A-Z])", " ", part).lower()))
    return out


def _word(names: Sequence[str]) -> str | None:
    """The one finger word the names carry (the most frequent; ``None`` on a tie)."""
    counts: dict[str, int] = {}
    for name in names:
        for tok in _tokens(name):
            shadow = _SHADOW.fullmatch(tok)
            word = FINGER_WORDS.get(shadow.group(1) if shadow else tok)
            if word is not None:
                counts[word] = counts.get(word, 0) + 1
    if not counts:
        return None
    best = max(counts.values())
    top = [w for w, c in counts.items() if c == best]
    return top[0] if len(top) == 1 else None


def _chain_names(robot, chain: Sequence[str]) -> list[str]:
    """The names that belong to one finger: its joints, their child links, and every
    joint and link fixed below its distal link (tip frames)."""
    names = list(chain)
    names += [robot.joint(j).child for j in chain]
    stack = [robot.joint(chain[-1]).child]
    while stack:
        for j in robot.child_joints(stack.pop()):
            if j.type not in _urdf.MOVABLE_TYPES:
                names += [j.name, j.child]
                stack.append(j.child)
    return names


def _number(chains: Sequence[Sequence[str]]) -> list[str] | None:
    """``finger_<n>`` from the first number that tells the chains apart in their joint
    names' common prefix (``bh_j32_joint`` -> ``finger_3``; ``joint_f1_1`` ->
    ``finger_1``), or ``None``."""
    out = []
    for chain in chains:
        names = list(chain)
        prefix = names[0]
        for other in names[1:]:
            k = 0
            while k < min(len(prefix), len(other)) and prefix[k] == other[k]:
                k += 1
            prefix = prefix[:k]
        if len(names) == 1:
            prefix = re.sub(r"\d+\D*$", "", prefix) or prefix
        nums = re.findall(r"\d+", prefix)
        if not nums:
            return None
        out.append(nums[-1])
    return [f"finger_{n}" for n in out] if len(set(out)) == len(out) else None


def finger_names(chains: Sequence[Sequence[str]], robot=None) -> list[str]:
    """Names for the fingers of a hand, from the file, stable across files of one hand.

    In order, the first rule that names every finger distinctly wins:

    1. a finger word (:data:`FINGER_WORDS`: thumb, index, middle, ring, little, the
       Shadow hand's ``th``/``ff``/``mf``/``rf``/``lf``, left/right) in the names of the
       finger's joints, links and tip frames (needs ``robot``);
    2. each chain's common joint-name prefix, less the part every finger shares
       (``soft_hand_index_...`` -> ``index``, ``joint_f1_...`` -> ``f1``);
    3. ``finger_<n>``, from the number that tells the chains' joint names apart
       (``bh_j32_joint``, ``bh_j33_joint`` -> ``finger_3``);
    4. ``finger0``, ``finger1``, ... as a last resort.

    Args:
        chains: Each finger's movable joints, base to tip.
        robot: The loaded description (for rule 1); ``None``: joint names only.
    """
    chains = [list(c) for c in chains]
    if robot is not None:
        words = [_word(_chain_names(robot, c)) for c in chains]
        if all(words) and len(set(words)) == len(words):
            return [str(w) for w in words]
    elif chains:
        words = [_word(c) for c in chains]
        if all(words) and len(set(words)) == len(words):
            return [str(w) for w in words]
    own = []
    for chain in chains:
        p = _common_prefix(chain) if len(chain) > 1 else chain[0].rsplit("_joint", 1)[0] + "_"
        own.append(p)
    shared = _common_prefix(own) if len(own) > 1 else ""
    labels = [p[len(shared) :].strip("_") for p in own]
    if all(labels) and len(set(labels)) == len(labels):
        return labels
    numbered = _number(chains) if len(chains) > 1 else None
    if numbered is not None:
        return numbered
    out = [label or f"finger{i}" for i, label in enumerate(labels)]
    seen: dict[str, int] = {}
    for i, label in enumerate(out):
        if out.count(label) > 1:
            seen[label] = seen.get(label, 0) + 1
            out[i] = f"{label}{seen[label]}"
    return out
