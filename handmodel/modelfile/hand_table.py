"""The ``[hand]`` table of a model file: :class:`HandTable`.

What :meth:`~handmodel.Hand.from_urdf` needs beyond the URDF for a whole hand (the
format is described in :mod:`handmodel.modelfile`): the palm to keep, the joints driven
per posture [rad], the fingertips [m] and the phalanges of each finger.
:func:`as_hand_table` reads the table of a parsed file into one; a
:class:`~handmodel.modelfile.schema.ModelFile` with a ``[hand]`` table describes a hand.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

from ..exceptions import ModelFileError
from ._checks import hand_inputs, hand_phalanges, hand_tips

__all__ = ["HandTable", "as_hand_table"]

_HAND_KEYS = ("palm", "inputs", "tips", "phalanges")


@dataclass(frozen=True)
class HandTable:
    """The ``[hand]`` table: what :meth:`Hand.from_urdf` needs beyond the URDF.

    Attributes:
        palm: Keep only the fingers leaving this link (a file with two hands), or ``None``.
        inputs: ``{joint: angle}`` [rad] of the joints driven per posture.
        tips: One tip for every finger (a link name or (3,) point [m] in the distal link
            frame), ``{finger: tip}``, or ``None``.
        phalanges: ``{finger: (links, ...)}`` to choose a finger's phalanges.
        where: The model file, for messages.

    Raises:
        ModelFileError: A value of the wrong form (the message names the key).
    """

    palm: str | None = None
    inputs: Mapping[str, float] = field(default_factory=dict)
    tips: str | tuple[float, ...] | Mapping[str, str | tuple[float, ...]] | None = None
    phalanges: Mapping[str, tuple[str, ...]] = field(default_factory=dict)
    where: str = "model"

    def __post_init__(self) -> None:
        w = self.where
        if self.palm is not None and not isinstance(self.palm, str):
            raise ModelFileError(
                f'{w}: [hand] palm must be a link name (palm = "link"), got {self.palm!r}'
            )
        object.__setattr__(self, "inputs", hand_inputs(self.inputs, w))
        object.__setattr__(self, "tips", hand_tips(self.tips, w))
        object.__setattr__(self, "phalanges", hand_phalanges(self.phalanges, w))

    def to_dict(self) -> dict[str, Any]:
        """The ``[hand]`` table (sub-tables as nested mappings)."""
        out: dict[str, Any] = {
            "palm": self.palm,
            "tips": _plain_tips(self.tips),
            "inputs": dict(self.inputs),
            "phalanges": {k: list(v) for k, v in self.phalanges.items()},
        }
        return {k: v for k, v in out.items() if v is not None and (k == "tips" or v != {})}


def _plain_tips(tips):
    """Tips as TOML values: points as lists, ``{finger: tip}`` as a table."""
    if isinstance(tips, Mapping):
        return {k: v if isinstance(v, str) else list(v) for k, v in tips.items()}
    if tips is None or isinstance(tips, str):
        return tips
    return list(tips)


def as_hand_table(tab, where: str) -> HandTable | None:
    """``[hand]`` as a :class:`HandTable` (or ``None``).

    Args:
        tab: The parsed table, a :class:`HandTable`, or ``None`` (no ``[hand]`` table).
        where: The model file, for messages.

    Raises:
        ModelFileError: Not a table, or a key ``[hand]`` does not have (the message
            lists its keys).
    """
    if tab is None or isinstance(tab, HandTable):
        return tab
    if not isinstance(tab, Mapping):
        raise ModelFileError(f"{where}: [hand] must be a table, got {tab!r}")
    bad = sorted(set(tab) - set(_HAND_KEYS))
    if bad:
        raise ModelFileError(
            f"{where}: unknown key(s) {', '.join(bad)} in [hand]; keys: "
            + ", ".join(_HAND_KEYS)
            + " (package_dirs belongs in [model], locked joints in [locked])"
        )
    return HandTable(**dict(tab), where=where)
