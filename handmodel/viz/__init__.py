"""See the forces in the browser: a meshcat viewer, live and as one HTML page.

``ForceViewer(finger)`` draws a :class:`~handmodel.Finger` (or a :class:`~handmodel.Hand`)
from its URDF visuals with an arrow per phalanx for its contact force; ``show`` updates it
live, ``animate`` replays a whole trajectory with meshcat's timeline, ``save_html`` writes
a self-contained page. Forces are given as an :class:`~handmodel.Estimate`, a
:class:`~handmodel.HandEstimate` or arrays [N], normalised once into a
:class:`~handmodel.viz.forces.ForceFrame` per finger and instant. The live server
listens on 127.0.0.1 only unless told otherwise.

Modules: :mod:`.viewer` (``ForceViewer``), :mod:`.forces` (input normalisation),
:mod:`.arrows` (arrow style and the one arrow state machine), :mod:`.scene` (link
visuals, camera, labels, legend), :mod:`.server` (the loopback meshcat server).
"""

from .arrows import ArrowStyle
from .forces import ForceFrame
from .server import MeshcatServer, SceneRecord
from .viewer import ForceViewer, ViewerWarning, demo_page

__all__ = [
    "ArrowStyle",
    "ForceFrame",
    "ForceViewer",
    "MeshcatServer",
    "SceneRecord",
    "ViewerWarning",
    "demo_page",
]
