"""The viewer in a real browser: headless Chromium screenshots of the saved page and of
the live page, checked where the finger and the arrows project."""

from __future__ import annotations

import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

from handmodel.paper import demo
from handmodel.viz import ForceViewer
from handmodel.viz.viewer import CAMERA_FOV

CHROMIUM = next(
    (shutil.which(n) for n in ("chromium", "chromium-browser") if shutil.which(n)), None
)
pytestmark = pytest.mark.skipif(
    CHROMIUM is None,
    reason="headless Chromium not found (Debian: apt-get install chromium; .ci/run does)",
)
WIDTH, HEIGHT = 800, 600  # the 4:3 window the viewer frames its camera for
FLAGS = [
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--enable-unsafe-swiftshader",
    "--use-angle=swiftshader",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    # nothing may come from the network: every host but loopback is unresolvable
    "--host-resolver-rules=MAP * ~NOTFOUND, EXCLUDE 127.0.0.1",
    f"--window-size={WIDTH},{HEIGHT}",
    "--virtual-time-budget=3000",
]


@pytest.fixture(scope="module")
def result():
    return demo.run()


#: Chromium's own background services, seen in its network log whatever the page.
BROWSER_HOSTS = {
    "clients2.google.com",
    "update.googleapis.com",
    "accounts.google.com",
    "android.clients.google.com",
}
#: URL prefixes of Chromium's own background fetches (not made by the page).
BROWSER_URLS = ("https://www.google.com/async/folae",)


def screenshot(url: str, tmp_path: Path, name: str, netlog: Path | None = None) -> np.ndarray:
    """(H, W, 3) uint8 screenshot of ``url`` (and Chromium's network log to ``netlog``)."""
    from PIL import Image

    png = tmp_path / f"{name}.png"
    profile = tmp_path / f"profile-{name}"
    cmd = [CHROMIUM, *FLAGS, f"--user-data-dir={profile}", f"--screenshot={png}", url]
    if netlog is not None:
        cmd.insert(1, f"--log-net-log={netlog}")
    try:
        subprocess.run(cmd, capture_output=True, timeout=60, check=False)
    except subprocess.TimeoutExpired:
        pytest.fail(f"chromium did not finish within 60 s on {url}")
    assert png.is_file(), f"chromium wrote no screenshot of {url}"
    return np.asarray(Image.open(png).convert("RGB"))


def page_requests(netlog: Path) -> set[str]:
    """Network URLs a page asked for: every http(s)/ws URL in Chromium's network log but
    its own background services and the loopback server."""
    import re
    from urllib.parse import urlsplit

    urls = set(re.findall(r'"url":"((?:https?|wss?)://[^"]*)"', netlog.read_text()))
    return {
        u
        for u in urls
        if urlsplit(u).hostname not in BROWSER_HOSTS | {"127.0.0.1"}
        and not u.startswith(BROWSER_URLS)
    }


def project(viewer: ForceViewer, points) -> np.ndarray:
    """Pixel (column, row) of base-frame points, from the viewer's camera: a pinhole at
    ``viewer.camera`` (relative to ``viewer.offset``) looking at the offset, ``viewer.up``
    up, with meshcat's vertical field of view, on the WIDTH x HEIGHT window."""
    p = np.atleast_2d(points) - viewer.offset - viewer.camera
    forward = -viewer.camera / np.linalg.norm(viewer.camera)
    right = np.cross(forward, viewer.up)
    right /= np.linalg.norm(right)
    up = np.cross(right, forward)
    depth = p @ forward
    t = np.tan(np.radians(CAMERA_FOV / 2))
    x = (p @ right) / (depth * t * WIDTH / HEIGHT)
    y = (p @ up) / (depth * t)
    return np.column_stack([(x + 1) / 2 * WIDTH, (1 - y) / 2 * HEIGHT])


def warm(img):
    """Pixels of the estimated-force colours (yellow to red)."""
    r, g, b = (img[..., i].astype(int) for i in range(3))
    return (r > 110) & (r > b + 90) & (r >= g) & (b < 90)


def blue(img):
    """Pixels of the true-force colour."""
    r, g, b = (img[..., i].astype(int) for i in range(3))
    return (b > 110) & (b > r + 70) & (b > g + 20)


def green(img):
    """Pixels of the error-bar colour."""
    r, g, b = (img[..., i].astype(int) for i in range(3))
    return (g > 90) & (g > r + 60) & (g > b + 40)


def grey(img):
    """Pixels of the finger's grey links (neither background white nor coloured)."""
    r, g, b = (img[..., i].astype(int) for i in range(3))
    spread = np.max([r, g, b], axis=0) - np.min([r, g, b], axis=0)
    return (spread < 30) & (r < 215) & (r > 40)


def around(mask, pixel, half=10) -> int:
    c, r = (round(float(v)) for v in pixel)
    return int(mask[max(r - half, 0) : r + half + 1, max(c - half, 0) : c + half + 1].sum())


def arrow_points(viewer, finger, q, forces, true=False):
    """Midpoints of each drawn arrow, in the base frame [m]."""
    s = viewer.style
    pts, dirs, _ = finger.contact_frames(q)
    rot = finger.kinematics(q)[1][0]
    out = []
    for k, F in enumerate(forces):
        p = pts[0, k]
        if true:
            p = p + s.true_offset * rot[k] @ finger.phalanx_info[k].direction
        out.append(p + 0.6 * s.length(F) * dirs[0, k])
    return np.array(out)


def check_scene(img, viewer, finger, q, est_forces, true_forces=None):
    mids = arrow_points(viewer, finger, q, est_forces)
    for k, px in enumerate(project(viewer, mids)):
        n = around(warm(img), px)
        if est_forces[k] > viewer.style.min_force:
            assert n >= 8, f"no arrow colour at phalanx {k}'s arrow ({px.round()}): {n} px"
    if true_forces is not None:
        tm = arrow_points(viewer, finger, q, true_forces, true=True)
        for k, px in enumerate(project(viewer, tm)):
            if true_forces[k] > viewer.style.min_force:
                assert around(blue(img), px) >= 8, f"no true-force colour at phalanx {k}"
    mid = finger.kinematics(q)[0][0] + 0.0  # link origins: on the phalanx axes
    centres = [
        mid[k] + finger.kinematics(q)[1][0, k] @ (0.5 * (p.start + p.end) - p.start)
        for k, p in enumerate(finger.phalanx_info)
    ]
    for k, px in enumerate(project(viewer, centres)):
        assert around(grey(img), px, 6) >= 30, f"finger colour missing at phalanx {k}"


def test_saved_page_shows_the_finger_and_its_arrows_offline(result, tmp_path):
    with ForceViewer(result.finger, serve=False, labels=False) as v:
        v.show(result.q, result.true_forces, true_forces=result.true_forces)
        page = v.save_html(tmp_path / "page.html")
    img = screenshot(page.as_uri(), tmp_path, "saved", netlog=tmp_path / "saved.json")
    assert page_requests(tmp_path / "saved.json") == set()
    check_scene(img, v, result.finger, result.q, result.true_forces, result.true_forces)
    # and no arrow colour where no force acts: the middle phalanx carries none
    mids = project(v, arrow_points(v, result.finger, result.q, [0.0, 0.3, 0.0]))
    assert around(warm(img), mids[1], 4) == 0


def test_zero_forces_draw_no_arrow(result, tmp_path):
    with ForceViewer(result.finger, serve=False, labels=False) as v:
        v.show(result.q, np.zeros(3), true_forces=np.zeros(3))
        page = v.save_html(tmp_path / "zero.html")
    img = screenshot(page.as_uri(), tmp_path, "zero")
    assert warm(img).sum() == 0 and blue(img).sum() == 0
    assert grey(img).sum() > 2000  # the finger is there


def test_live_page_follows_show(result, tmp_path):
    with ForceViewer(result.finger, labels=False) as v:
        v.show(result.q, np.zeros(3))
        v.show(result.q, result.estimates["paper"])  # the last update is what shows
        img = screenshot(v.url, tmp_path, "live")
        assert v.connected
    check_scene(img, v, result.finger, result.q, result.estimates["paper"].forces)


def test_animation_advances_to_its_last_frame(result, tmp_path):
    T = 10
    qs = np.linspace(0.0, 1.0, T)[:, None] * result.q
    fs = np.linspace(0.0, 1.0, T)[:, None] * result.true_forces
    with ForceViewer(result.finger, serve=False, labels=False) as v:
        v.animate(qs, fs, dt=0.05)  # 0.45 s, well inside the 3 s virtual-time budget
        page = v.save_html(tmp_path / "anim.html")
    img = screenshot(page.as_uri(), tmp_path, "anim")
    # frame 0 has no force: arrows seen are the animation's later frames
    check_scene(img, v, result.finger, result.q, result.true_forces)


def test_demo_page_has_its_legend(result, tmp_path):
    from handmodel.viz import demo_page

    page, url = demo_page(result, tmp_path / "demo.html", serve=False)
    assert url is None
    img = screenshot(page.as_uri(), tmp_path, "demo")
    # legend on the right half: dark text pixels and the colour swatches
    right = img[:, WIDTH // 2 :]
    dark = (right.astype(int).sum(axis=2) < 200).sum()
    assert dark > 300, "legend text missing"
    assert warm(right).sum() > 200 and blue(right).sum() > 50


def test_network_log_catches_an_external_load(tmp_path):
    """Positive control of the offline check above: an external image is seen."""
    page = tmp_path / "external.html"
    page.write_text('<html><body><img src="https://example.com/a.png"></body></html>')
    screenshot(page.as_uri(), tmp_path, "external", netlog=tmp_path / "external.json")
    assert page_requests(tmp_path / "external.json") == {"https://example.com/a.png"}


def test_show_after_animate_takes_over_in_the_browser(result, tmp_path):
    qs = np.linspace(0.5, 1.0, 5)[:, None] * result.q
    fs = np.linspace(0.2, 1.0, 5)[:, None] * result.true_forces
    with ForceViewer(result.finger, serve=False, labels=False) as v:
        v.animate(qs, fs, dt=0.05)
        v.show(result.q, np.zeros(3))
        page = v.save_html(tmp_path / "after.html")
    img = screenshot(page.as_uri(), tmp_path, "after")
    assert warm(img).sum() == 0 and grey(img).sum() > 2000


def test_error_bars_show_beyond_the_arrow_tips(result, tmp_path):
    import handmodel as hm
    from handmodel.designs import softhand

    est = hm.ContactEstimator(
        result.finger, softhand.DEFAULTS.ligament(), softhand.DEFAULTS.r
    ).estimate(result.q, demo.TENDON_FORCE, g=demo.GRAVITY, noise=hm.Noise(q=0.01, f=0.2))
    with ForceViewer(result.finger, serve=False, labels=False) as v:
        v.show(result.q, est.forces)  # no std: no error bar
        plain = v.save_html(tmp_path / "plain.html")
        v.show(result.q, est)
        page = v.save_html(tmp_path / "bars.html")
    assert green(screenshot(plain.as_uri(), tmp_path, "plain")).sum() == 0
    img = screenshot(page.as_uri(), tmp_path, "bars")
    s = v.style
    shown = [k for k in range(3) if est.forces[k] > s.min_force and est.std[k] > 0.05]
    assert shown, "the test needs a phalanx with a force and a visible std"
    for k in shown:
        p, d = est.points[k], est.directions[k]
        tip = s.scale * est.forces[k]
        high = p + (tip + s.scale * est.std[k]) * d
        beyond = p + (tip + 0.5 * s.scale * est.std[k]) * d  # on the bar, past the head
        for what, point in (("end", high), ("bar", beyond)):
            px = project(v, point)[0]
            n = around(green(img), px, 4)
            assert n >= 3, f"no error-bar colour at phalanx {k}'s bar {what} ({px.round()}): {n}"


# ---------------------------------------------------------------------- any flexion axis
def _axis_finger(axis, along):
    """A three-phalanx finger flexing about ``axis``, its phalanges along ``along``."""
    import handmodel as hm
    from handmodel.description import urdf as hm_urdf

    a = " ".join(str(float(c)) for c in axis)
    size = [0.012, 0.012, 0.012]
    size[int(np.argmax(np.abs(along)))] = 0.03
    box = " ".join(map(str, size))

    def geo(x):
        return f"<origin xyz='{x}'/><geometry><box size='{box}'/></geometry>"

    half = " ".join(str(0.015 * c) for c in along)
    step = " ".join(str(0.03 * c) for c in along)
    link = (
        "<inertial><mass value='0.01'/><inertia ixx='1e-7' ixy='0' ixz='0' iyy='1e-7' "
        f"iyz='0' izz='1e-7'/></inertial><visual>{geo(half)}</visual>"
        f"<collision>{geo(half)}</collision>"
    )
    xml = [f'<robot name="f"><link name="base"><visual>{geo("0 0 0")}</visual></link>']
    parent, origin = "base", "0 0 0"
    for i in range(3):
        xml.append(
            f'<joint name="j{i}" type="revolute"><parent link="{parent}"/>'
            f'<child link="p{i}"/><origin xyz="{origin}"/><axis xyz="{a}"/>'
            f'<limit lower="0" upper="1.5" effort="1" velocity="1"/></joint>'
            f'<link name="p{i}">{link}</link>'
        )
        parent, origin = f"p{i}", step
    xml.append(
        f'<joint name="tip" type="fixed"><parent link="p2"/><child link="tip"/>'
        f'<origin xyz="{step}"/></joint><link name="tip"/></robot>'
    )
    return hm.Finger.from_description(hm_urdf.load("".join(xml), from_string=True))


def _extent(mask) -> float:
    """Diagonal of the bounding box of a pixel mask [px] (0 when empty)."""
    rows, cols = np.nonzero(mask)
    if not len(rows):
        return 0.0
    return float(np.hypot(np.ptp(rows), np.ptp(cols)))


def test_viewer_faces_the_flexion_plane_for_any_axis(tmp_path):
    """Fingers flexing about x, y and z: the arrows take the same room on screen and the
    finger is in view (on main, the z finger was seen edge-on)."""
    cases = {
        "x": ((1, 0, 0), (0, 1, 0)),
        "y": ((0, 1, 0), (1, 0, 0)),
        "z": ((0, 0, 1), (1, 0, 0)),
        "-z": ((0, 0, -1), (0, 1, 0)),
    }
    q, forces = np.array([0.3, 0.4, 0.5]), np.array([0.6, 0.5, 0.4])
    area, extent = {}, {}
    for name, (axis, along) in cases.items():
        finger = _axis_finger(axis, along)
        with ForceViewer(finger, serve=False, labels=False) as v:
            v.show(q, forces)
            page = v.save_html(tmp_path / f"axis{name}.html")
        img = screenshot(page.as_uri(), tmp_path, f"axis{name}")
        check_scene(img, v, finger, q, forces)  # arrows and phalanges where projected
        np.testing.assert_allclose(
            abs(v.camera @ np.asarray(axis, float)), np.linalg.norm(v.camera)
        )
        area[name], extent[name] = int(warm(img).sum()), _extent(warm(img))
        assert grey(img).sum() > 2000, f"finger flexing about {name} not in view"
    for what, values in (("area", area), ("extent", extent)):
        lo, hi = min(values.values()), max(values.values())
        assert lo > 0 and hi / lo < 1.5, f"arrow {what} differs across axes: {values}"
