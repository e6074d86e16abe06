"""Contacts: where on each phalanx the estimated force acts, and along which direction."""

from __future__ import annotations

from collections.abc import Container, Mapping, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from ..exceptions import ContactError

if TYPE_CHECKING:
    from numpy.typing import ArrayLike

    from ..description.tree import Phalanx


@dataclass(frozen=True)
class Contact:
    """One contact per phalanx (hypotheses H1*, H2* of the paper).

    Attributes:
        link: The phalanx link the contact is on.
        point: (3,) contact point in the link frame [m].
        direction: (3,) unit vector in the link frame along which the phalanx pushes on
            the object: the outward normal of the palmar surface. The object's reaction
            on the phalanx is ``-force * direction``. Normalised on construction.
    """

    link: str
    point: np.ndarray
    direction: np.ndarray

    if TYPE_CHECKING:  # the constructor takes array-likes; __post_init__ stores arrays

        def __init__(self, link: str, point: ArrayLike, direction: ArrayLike) -> None: ...

    def __post_init__(self) -> None:
        point = np.array(self.point, dtype=float).reshape(-1)
        direction = np.array(self.direction, dtype=float).reshape(-1)
        if point.shape != (3,) or not np.all(np.isfinite(point)):
            raise ContactError(
                f"contact on {self.link!r}: point must be 3 finite numbers [m], got "
                f"{self.point!r}",
                link=self.link,
            )
        if direction.shape != (3,) or not np.all(np.isfinite(direction)):
            raise ContactError(
                f"contact on {self.link!r}: direction must be 3 finite numbers, got "
                f"{self.direction!r}",
                link=self.link,
            )
        norm = np.linalg.norm(direction)
        if norm < 1e-12:
            raise ContactError(
                f"contact on {self.link!r}: direction is zero; give the outward normal of "
                "the phalanx surface, e.g. (0, 1, 0)",
                link=self.link,
            )
        direction = direction / norm
        point.setflags(write=False)
        direction.setflags(write=False)
        object.__setattr__(self, "point", point)
        object.__setattr__(self, "direction", direction)

    @classmethod
    def coerce(cls, link: str, value) -> Contact:
        """A contact from a ``Contact``, ``(point, direction)`` or a dict of those keys."""
        if isinstance(value, Contact):
            if value.link != link:
                raise ContactError(f"contact given for {link!r} is on {value.link!r}", link=link)
            return value
        if isinstance(value, dict):
            try:
                return cls(link, value["point"], value["direction"])
            except KeyError as e:
                raise ContactError(
                    f"contact on {link!r} needs keys 'point' and 'direction'; missing {e}",
                    link=link,
                ) from None
        try:
            point, direction = value
        except (TypeError, ValueError):
            raise ContactError(
                f"contact on {link!r} must be (point_xyz, direction_xyz), got {value!r}",
                link=link,
            ) from None
        return cls(link, point, direction)


def contacts_for(
    phalanges: Sequence[Phalanx],
    contacts: Mapping[str, object] | None = None,
    links: Container[str] = (),
) -> list[Contact]:
    """One contact per phalanx, in phalanx order: the given ones (coerced by
    :meth:`Contact.coerce`), else the phalanx midpoint along its palmar normal
    (hypotheses H1*, H2*).

    Args:
        phalanges: The measured phalanges, base to tip.
        contacts: ``{link: contact}`` for the phalanges whose contact is not the default.
        links: Every link of the description, to tell a link that is not a phalanx from
            a name that is no link at all in the message.

    Raises:
        ContactError: A contact names a link that is not a phalanx, or is malformed.
    """
    given = dict(contacts or {})
    names = [p.link for p in phalanges]
    for link in given:
        if link not in names:
            hint = (
                "it is not a phalanx of this finger"
                if link in links
                else "no such link in the URDF"
            )
            raise ContactError(
                f"contact on unknown link {link!r} ({hint}); phalanges: {', '.join(names)}",
                link=link,
            )
    return [
        Contact.coerce(p.link, given[p.link])
        if p.link in given
        else Contact(p.link, p.midpoint, p.normal)
        for p in phalanges
    ]
