"""See the forces in the browser: a meshcat viewer, live and as one HTML page.

``ForceViewer(finger)`` draws a finger (or a hand) from its URDF visuals with an arrow
per phalanx for its contact force; ``show`` updates it live, ``animate`` replays a whole
trajectory with meshcat's timeline, ``save_html`` writes a self-contained page. The live
server listens on 127.0.0.1 only unless told otherwise.
"""

from .arrows import ArrowStyle
from .server import MeshcatServer, SceneRecord
from .viewer import ForceViewer, ViewerWarning, demo_page

__all__ = [
    "ArrowStyle",
    "ForceViewer",
    "MeshcatServer",
    "SceneRecord",
    "ViewerWarning",
    "demo_page",
]
