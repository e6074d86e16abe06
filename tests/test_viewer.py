"""The meshcat force viewer without a browser: scene contents, server, faults, CLI."""

from __future__ import annotations

import base64
import itertools
import re
import signal
import socket
import subprocess
import threading
import warnings
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

import handmodel as hm
from handmodel.cli import main as cli_main
from handmodel.designs import softhand
from handmodel.viz import ArrowStyle, ForceViewer, MeshcatServer, SceneRecord, ViewerWarning
from handmodel.viz.arrows import arrow_matrix, hex_color, ramp
from handmodel.viz.viewer import ROOT

REPO = Path(__file__).resolve().parent.parent
URDF = REPO / "urdf" / "softhand_finger.urdf"
Q = np.radians([31.94, 41.87, 59.33]) / 2  # the demo's equilibrium, half angles
FORCES = np.array([0.5, 0.0, 0.3])


# ---------------------------------------------------------------------- helpers
def node(viewer, path):
    from meshcat.servers.tree import find_node

    return find_node(viewer._record.tree, [p for p in path.split("/") if p])


def transform(viewer, path) -> np.ndarray:
    import umsgpack

    data = umsgpack.unpackb(node(viewer, path).transform)
    return np.array(data["matrix"]).reshape(4, 4).T


def prop(viewer, path, key):
    import umsgpack

    values = [umsgpack.unpackb(p) for p in node(viewer, path).properties]
    values = [v["value"] for v in values if v["property"] == key]
    return values[-1] if values else None


def commands(html: str) -> list[dict]:
    """Every drawing command embedded in a static page."""
    import umsgpack

    blobs = re.findall(r'fetch\("data:application/octet-binary;base64,([^"]+)"\)', html)
    return [umsgpack.unpackb(base64.b64decode(b)) for b in blobs]


def external_loads(html: str) -> list[str]:
    """src/href/url()/@import references to http(s) resources in a page."""
    pats = [
        r"""(?:src|href)\s*=\s*["']?\s*https?://[^"'\s>]*""",
        r"""url\(\s*["']?https?://[^)]*\)""",
        r"""@import\s+["']?(?:url\()?https?://\S*""",
    ]
    return [m for p in pats for m in re.findall(p, html, flags=re.IGNORECASE)]


@pytest.fixture
def offline(softhand_finger):
    v = ForceViewer(softhand_finger, serve=False)
    yield v
    v.close()


# ---------------------------------------------------------------------- arrows
def test_arrow_style_validates_its_values():
    for kwargs in (
        {"scale": 0.0},
        {"max_force": -1.0},
        {"levels": 0},
        {"levels": 2.5},
        {"head_fraction": 1.0},
        {"true_color": (0, 0, 2)},
        {"radius": float("nan")},
    ):
        with pytest.raises(hm.ParameterError, match="ArrowStyle"):
            ArrowStyle(**kwargs)


def test_colour_steps_hide_zero_and_grow_with_force():
    s = ArrowStyle(max_force=2.0, levels=4)
    assert s.level(0.0) == -1 and s.level(s.min_force) == -1
    np.testing.assert_array_equal(s.level([0.1, 0.5, 1.2, 1.99, 2.0, 50.0]), [0, 1, 2, 3, 3, 3])
    lows = [s.level_range(k)[0] for k in range(4)]
    np.testing.assert_allclose(lows, [0.0, 0.5, 1.0, 1.5])
    assert s.level_range(3)[1] == np.inf
    # the ramp runs yellow -> red: green falls strictly, blue stays 0
    greens = [ramp(t)[1] for t in np.linspace(0, 1, 9)]
    assert all(a > b for a, b in itertools.pairwise(greens))
    assert hex_color((1.0, 0.5, 0.0)) == 0xFF8000
    np.testing.assert_allclose(s.length(-0.4), 0.4 * s.scale)


def test_arrow_matrix_puts_the_tip_at_point_plus_length_along_direction(rng):
    for _ in range(5):
        p, d = rng.normal(size=3), rng.normal(size=3)
        T = arrow_matrix(p, d, 0.07)
        u = d / np.linalg.norm(d)
        np.testing.assert_allclose(T @ [0, 0, 0, 1], [*p, 1], atol=1e-15)
        np.testing.assert_allclose(T @ [0, 1, 0, 1], [*(p + 0.07 * u), 1], atol=1e-14)
        # thickness unchanged: x and z stay unit and orthogonal to the arrow
        R = T[:3, :3]
        np.testing.assert_allclose(np.linalg.norm(R[:, [0, 2]], axis=0), 1.0)
        np.testing.assert_allclose(R[:, [0, 2]].T @ u, 0.0, atol=1e-15)
    with pytest.raises(hm.ParameterError, match="non-zero"):
        arrow_matrix(p, [0, 0, 0], 1.0)


# ---------------------------------------------------------------------- scene record
def test_scene_record_keeps_only_the_last_value_of_a_property():
    import umsgpack

    rec = SceneRecord()
    for v in (True, False, True):
        cmd = {"type": "set_property", "path": "/meshcat/a", "property": "visible", "value": v}
        rec.handle([b"set_property", b"/meshcat/a", umsgpack.packb(cmd)])
    cmd = {
        "type": "set_property",
        "path": "/meshcat/a",
        "property": "color",
        "value": [1, 0, 0, 1],
    }
    rec.handle([b"set_property", b"/meshcat/a", umsgpack.packb(cmd)])
    props = [umsgpack.unpackb(p) for p in rec.tree["meshcat"]["a"].properties]
    assert [(p["property"], p["value"]) for p in props] == [
        ("visible", True),
        ("color", [1, 0, 0, 1]),
    ]
    html = rec.static_html()
    assert "MeshCat.Viewer" in html and len(commands(html)) == 2


# ---------------------------------------------------------------------- scene contents
def test_links_are_placed_by_the_finger_kinematics(offline, softhand_finger):
    offline.show(Q, FORCES)
    origins, rotations, _ = softhand_finger.kinematics(Q)
    for k, link in enumerate(softhand_finger.phalanges):
        T = transform(offline, f"{ROOT}/links/{link}")
        np.testing.assert_allclose(T[:3, 3], origins[0, k], atol=1e-12)
        np.testing.assert_allclose(T[:3, :3], rotations[0, k], atol=1e-12)
    # the whole scene is shifted so that offset sits at meshcat's origin
    np.testing.assert_allclose(transform(offline, ROOT)[:3, 3], -offline.offset)


def test_arrows_start_at_the_contact_and_scale_with_the_force(offline, softhand_finger):
    s = offline.style
    offline.show(Q, FORCES, true_forces=[0.4, 0.0, 0.35])
    pts, dirs, _ = softhand_finger.contact_frames(Q)
    along = softhand_finger.kinematics(Q)[1][0, 0] @ softhand_finger.phalanx_info[0].direction
    for k, F in enumerate(FORCES):
        base = f"{ROOT}/forces/{softhand_finger.name}/{k}"
        visible = [
            prop(offline, f"{base}/estimated/level{lv}", "visible") for lv in range(s.levels)
        ]
        if F == 0:
            assert not any(visible)
            assert prop(offline, f"{base}/true", "visible") is False
            continue
        assert visible.index(True) == int(F / s.max_force * s.levels)
        assert visible.count(True) == 1
        T = transform(offline, f"{base}/estimated")
        np.testing.assert_allclose(T @ [0, 0, 0, 1], [*pts[0, k], 1], atol=1e-12)
        tip = pts[0, k] + s.scale * F * dirs[0, k]
        np.testing.assert_allclose(T @ [0, 1, 0, 1], [*tip, 1], atol=1e-12)
        assert prop(offline, f"{base}/true", "visible") is True
    Tt = transform(offline, f"{ROOT}/forces/{softhand_finger.name}/0/true")
    np.testing.assert_allclose(Tt[:3, 3], pts[0, 0] + s.true_offset * along, atol=1e-12)
    np.testing.assert_allclose(np.linalg.norm(Tt[:3, 1]), s.scale * 0.4)
    # forces going to zero hide the arrows again
    offline.show(Q, np.zeros(3))
    for k in range(3):
        base = f"{ROOT}/forces/{softhand_finger.name}/{k}"
        assert not any(prop(offline, f"{base}/estimated/level{lv}", "visible") for lv in range(8))
        assert prop(offline, f"{base}/true", "visible") is False


def test_an_estimate_is_drawn_at_its_own_contact_points(offline, softhand_finger):
    est = hm.ContactEstimator(
        softhand_finger, softhand.DEFAULTS.ligament(), softhand.DEFAULTS.r
    ).estimate(Q, 8.0, g=(0, 0, -9.81))
    offline.show(Q, est)
    k = int(np.argmax(est.forces))
    T = transform(offline, f"{ROOT}/forces/{softhand_finger.name}/{k}/estimated")
    tip = est.points[k] + offline.style.scale * est.forces[k] * est.directions[k]
    np.testing.assert_allclose(T @ [0, 1, 0, 1], [*tip, 1], atol=1e-12)


def _bar_ends(viewer, base):
    """Base-frame ends of an error bar: its low and high discs' centres and the bar's
    own two ends [m]."""
    T = transform(viewer, f"{base}/error")
    low = T @ transform(viewer, f"{base}/error/low") @ [0, 0, 0, 1]
    high = T @ transform(viewer, f"{base}/error/high") @ [0, 0, 0, 1]
    Tb = T @ transform(viewer, f"{base}/error/bar")
    return low[:3], high[:3], (Tb @ [0, -0.5, 0, 1])[:3], (Tb @ [0, 0.5, 0, 1])[:3]


def test_error_bars_cover_force_plus_minus_std(offline, softhand_finger):
    s = offline.style
    est = hm.ContactEstimator(
        softhand_finger, softhand.DEFAULTS.ligament(), softhand.DEFAULTS.r
    ).estimate(Q, 8.0, g=(0, 0, -9.81), noise=hm.Noise(q=0.01, f=0.2))
    assert est.std is not None and np.all(est.std[est.forces > 0] > 0)
    name = softhand_finger.name
    offline.show(Q, FORCES)  # no std: no bars
    for k in range(3):
        assert prop(offline, f"{ROOT}/forces/{name}/{k}/error", "visible") is False
    offline.show(Q, est)
    for k in range(3):
        base = f"{ROOT}/forces/{name}/{k}"
        if est.forces[k] == 0:  # no arrow, no bar
            assert prop(offline, f"{base}/error", "visible") is False
            continue
        assert prop(offline, f"{base}/error", "visible") is True
        p, d = est.points[k], est.directions[k]
        lo = p + s.scale * (est.forces[k] - est.std[k]) * d
        hi = p + s.scale * (est.forces[k] + est.std[k]) * d
        for got, want in zip(_bar_ends(offline, base), (lo, hi, lo, hi)):
            np.testing.assert_allclose(got, want, atol=1e-12)
    # an explicit std overrides the estimate's; a zero force or a zero std has no bar
    offline.show(Q, est, std=[0.1, 0.2, 0.0])
    base = f"{ROOT}/forces/{name}/0"
    high = _bar_ends(offline, base)[1]
    want = est.points[0] + s.scale * (est.forces[0] + 0.1) * est.directions[0]
    np.testing.assert_allclose(high, want, atol=1e-12)
    assert est.forces[1] == 0
    for k in (1, 2):
        assert prop(offline, f"{ROOT}/forces/{name}/{k}/error", "visible") is False
    offline.show(Q, FORCES)  # back to plain forces: bars hidden again
    assert prop(offline, f"{base}/error", "visible") is False
    with pytest.raises(hm.InputError, match="std"):
        offline.show(Q, FORCES, std=[0.1, -0.1, 0.0])
    with pytest.raises(hm.InputError, match="std"):
        offline.show(Q, FORCES, std=[0.1, 0.1])


def test_animated_error_bars_follow_each_frame(offline, softhand_finger):
    import umsgpack

    T = 4
    qs = np.tile(Q, (T, 1))
    fs = np.linspace(0.25, 1.0, T)[:, None] * FORCES
    sd = np.linspace(0.0, 0.3, T)[:, None] * np.ones(3)
    offline.animate(qs, fs, dt=0.1, std=sd)
    anim = umsgpack.unpackb(node(offline, "/").animation)
    clips = {a["path"]: a["clip"] for a in anim["animations"]}
    base = f"{ROOT}/forces/{softhand_finger.name}/0/error"
    high = {t["name"]: t for t in clips[f"{base}/high"]["tracks"]}[".position"]["keys"]
    # frame 0 has std 0: no bar; then the high end at scale * (F + s) along the arrow
    assert [k["time"] for k in high] == list(range(1, T))
    s = offline.style
    np.testing.assert_allclose(
        [k["value"][1] for k in high], s.scale * (fs[1:, 0] + sd[1:, 0]), atol=1e-12
    )
    vis = {t["name"]: t for t in clips[base]["tracks"]}[".visible"]["keys"]
    assert [(k["time"], k["value"]) for k in vis] == [(0, False), (1, True)]


def test_bad_inputs_name_the_argument(offline):
    with pytest.raises(hm.InputError, match=r"q of finger .* must be 3"):
        offline.show([0.1, 0.2], FORCES)
    with pytest.raises(hm.InputError, match="forces"):
        offline.show(Q, [1.0, np.nan, 0.0])
    with pytest.raises(hm.InputError, match="dt"):
        offline.animate(np.tile(Q, (3, 1)), np.zeros((3, 3)), dt=0.0)
    with pytest.raises(hm.InputError, match="frames"):
        offline.animate(np.tile(Q, (3, 1)), np.zeros((2, 3)), dt=0.1)
    with pytest.raises(hm.ViewerError, match="Finger or a hand"):
        ForceViewer(object(), serve=False)


def test_animation_holds_every_frame_with_its_timeline(offline, softhand_finger):
    import umsgpack

    T = 5
    qs = np.linspace(0.2, 1.0, T)[:, None] * Q
    fs = np.linspace(0.0, 1.0, T)[:, None] * FORCES
    offline.animate(qs, fs, dt=0.1, true_forces=fs)
    anim = umsgpack.unpackb(node(offline, "/").animation)
    clips = {a["path"]: a["clip"] for a in anim["animations"]}
    name = softhand_finger.name
    clip = clips[f"{ROOT}/forces/{name}/0/estimated"]
    assert clip["fps"] == pytest.approx(10.0)
    tracks = {t["name"]: t for t in clip["tracks"]}
    scale = tracks[".scale"]["keys"]
    # frame 0 has zero force: no key; then length = scale * force
    assert [k["time"] for k in scale] == list(range(1, T))
    lengths = [k["value"][1] for k in scale]
    np.testing.assert_allclose(lengths, offline.style.scale * fs[1:, 0])
    # link positions follow the kinematics at every frame
    link = softhand_finger.phalanges[2]
    pos = {t["name"]: t for t in clips[f"{ROOT}/links/{link}"]["tracks"]}[".position"]["keys"]
    origins = softhand_finger.kinematics(qs)[0][:, 2]
    np.testing.assert_allclose([k["value"] for k in pos], origins, atol=1e-12)
    # the level shown switches with the force: zero (hidden) at frame 0
    vis = {
        lv: {t["name"]: t for t in clips[f"{ROOT}/forces/{name}/0/estimated/level{lv}"]["tracks"]}
        for lv in range(8)
        if f"{ROOT}/forces/{name}/0/estimated/level{lv}" in clips
    }
    first = {lv: v[".visible"]["keys"][0] for lv, v in vis.items()}
    assert all(k["time"] == 0 and k["value"] is False for k in first.values())
    assert anim["options"]["play"] is True


def test_saved_page_is_self_contained(offline, tmp_path):
    offline.show(Q, FORCES)
    path = offline.save_html(tmp_path / "sub" / "page.html")
    html = path.read_text()
    assert "MeshCat.Viewer" in html and "main.min.js" not in html.split("<script>")[0]
    assert external_loads(html) == []
    # the detector itself finds such loads
    assert external_loads('<script src="https://cdn.example/x.js"></script>') != []
    types = {c["type"] for c in commands(html)}
    assert {"set_object", "set_transform", "set_property"} <= types


def test_missing_mesh_names_the_link_and_the_fix(tmp_path):
    text = softhand.finger_urdf().replace(
        '<visual><origin xyz="0.0045 0 0" rpy="0 0 0"/><geometry><box size="0.022 0.016 0.014"/>',
        '<visual><origin xyz="0.0045 0 0" rpy="0 0 0"/><geometry>'
        '<mesh filename="package://fingerpkg/meshes/phalanx.stl"/>',
        1,
    )
    urdf = tmp_path / "finger.urdf"
    urdf.write_text(text)
    finger = hm.Finger.from_urdf(urdf)
    with pytest.raises(hm.ViewerError, match=r"proximal_link.*phalanx\.stl.*package_dirs"):
        ForceViewer(finger, serve=False)
    # with the package folder given, the mesh is read and drawn
    import trimesh

    mesh_dir = tmp_path / "pkgs" / "fingerpkg" / "meshes"
    mesh_dir.mkdir(parents=True)
    box = trimesh.creation.box((0.022, 0.016, 0.014))
    box.export(mesh_dir / "phalanx.stl")
    finger = hm.Finger.from_urdf(urdf, package_dirs=[tmp_path / "pkgs"])
    v = ForceViewer(finger, serve=False)
    import umsgpack

    obj = umsgpack.unpackb(node(v, f"{ROOT}/links/softhand_finger_proximal_link/visual0").object)
    geo = obj["object"]["geometries"][0]
    assert geo["type"] == "BufferGeometry"
    assert len(geo["data"]["attributes"]["position"]["array"].data) == 4 * 3 * len(box.vertices)
    v.close()


def _two_finger_robot():
    from lxml import etree

    a = etree.fromstring(softhand.finger_urdf(name="a").encode())
    b = etree.fromstring(softhand.finger_urdf(2, rolling=False, name="b").encode())
    for el in b:
        if el.tag in ("link", "joint"):
            a.append(el)
    etree.SubElement(a, "joint", name="mount_b", type="fixed")
    j = a[-1]
    etree.SubElement(j, "parent", link="a_base")
    etree.SubElement(j, "child", link="b_base")
    etree.SubElement(j, "origin", xyz="0 0.03 0", rpy="0 0 0")
    robot = hm.description.load(etree.tostring(a, encoding="unicode"), from_string=True)
    chain = [j for j in robot.movable_joints]
    fa = hm.Finger.from_description(
        robot, chain=[j for j in chain if j.startswith("a_")], name="a"
    )
    fb = hm.Finger.from_description(
        robot, chain=[j for j in chain if j.startswith("b_")], name="b"
    )
    return fa, fb


def _hand_with(hand, fingers):
    """``hand`` with other fingers (the constructor takes any)."""
    return hm.Hand(
        hand.robot,
        fingers,
        hand.chains,
        hand.coupling,
        hand.split,
        hand.locked,
        hand.inputs,
        hand.palms,
    )


def test_a_hand_draws_every_finger_from_one_model():
    fa, fb = _two_finger_robot()
    hand = hm.Hand.from_description(fa.robot)  # fingers "a" and "b", as fa and fb
    v = ForceViewer(hand, serve=False)
    qa, qb = Q, np.array([0.3, 0.6])
    v.show({"a": qa, "b": qb}, {"a": FORCES, "b": [0.0, 0.2]})
    for f, q in ((fa, qa), (fb, qb)):
        origins = f.kinematics(q)[0][0]
        for k, link in enumerate(f.phalanges):
            np.testing.assert_allclose(transform(v, f"{ROOT}/links/{link}")[:3, 3], origins[k])
    tip = fb.contact_points(qb)[1] + v.style.scale * 0.2 * fb.contact_directions(qb)[1]
    T = transform(v, f"{ROOT}/forces/b/1/estimated")
    np.testing.assert_allclose(T @ [0, 1, 0, 1], [*tip, 1], atol=1e-12)
    # flat vectors in finger order are the same thing
    v.show(np.r_[qa, qb], np.r_[FORCES, 0.0, 0.4])
    assert prop(v, f"{ROOT}/forces/b/1/estimated/level3", "visible") is True
    with pytest.raises(hm.UnknownNameError, match="finger"):
        v.show({"a": qa, "c": qb}, None)
    v.close()
    other = hm.softhand.finger()
    with pytest.raises(hm.ViewerError, match="share"):
        ForceViewer(_hand_with(hand, {"a": fa, "x": other}), serve=False)


# ---------------------------------------------------------------------- server
def _non_loopback_ipv4() -> str | None:
    try:
        out = subprocess.run(
            ["ip", "-4", "-o", "addr", "show"], capture_output=True, text=True, timeout=5
        ).stdout
    except (OSError, subprocess.SubprocessError):
        out = ""
    ips = re.findall(r"inet (\d+\.\d+\.\d+\.\d+)", out)
    if not ips:
        try:
            ips = [socket.gethostbyname(socket.gethostname())]
        except OSError:
            ips = []
    ips = [ip for ip in ips if not ip.startswith("127.")]
    return ips[0] if ips else None


def _can_connect(host: str, port: int) -> bool:
    try:
        with socket.create_connection((host, port), timeout=2):
            return True
    except OSError:
        return False


def test_server_listens_on_loopback_only():
    ip = _non_loopback_ipv4()
    if ip is None:
        pytest.skip("this machine has no non-loopback IPv4 address to try")
    with MeshcatServer() as server:
        zmq_port = int(server.zmq_url.rsplit(":", 1)[1])
        assert _can_connect("127.0.0.1", server.port)  # positive control
        assert _can_connect("127.0.0.1", zmq_port)
        assert not _can_connect(ip, server.port), f"HTTP reachable on {ip}:{server.port}"
        assert not _can_connect(ip, zmq_port), f"ZeroMQ reachable on {ip}:{zmq_port}"
    assert not _can_connect("127.0.0.1", server.port)  # stopped with the viewer


@pytest.mark.parametrize("bind", ["127.0.0.1", "0.0.0.0"])
def test_busy_port_is_a_viewer_error_naming_it(bind):
    with socket.socket() as s:
        s.bind((bind, 0))
        s.listen()
        port = s.getsockname()[1]
        with pytest.raises(hm.ViewerError, match=rf"port {port} .*already in use.*port="):
            MeshcatServer(port=port)


def test_close_stops_the_server_process(softhand_finger):
    v = ForceViewer(softhand_finger)
    proc = v._server.process
    assert v.url.startswith("http://127.0.0.1:")
    assert v.browsers() == 0 and v.connected  # answers at once without a browser
    v.close()
    assert proc.poll() is not None
    v.close()  # idempotent
    with pytest.raises(hm.ViewerError, match="closed"):
        v.show(Q, FORCES)


def _returns_within(func, seconds):
    done = threading.Event()
    errors = []

    def run():
        try:
            func()
        except BaseException as e:  # reported to the test below
            errors.append(e)
        done.set()

    threading.Thread(target=run, daemon=True).start()
    finished = done.wait(seconds)
    if errors:
        raise errors[0]
    return finished


def test_show_after_the_server_died_reports_once_and_goes_on(softhand_finger, tmp_path):
    v = ForceViewer(softhand_finger)
    v._server.process.kill()
    v._server.process.wait()
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        assert _returns_within(lambda: [v.show(Q, FORCES * a) for a in (1, 2, 3)], 20)
    assert [w.category for w in caught] == [ViewerWarning]
    assert "live view lost" in str(caught[0].message)
    assert not v.connected
    # the scene is still recorded and saved
    html = v.save_html(tmp_path / "after.html").read_text()
    assert any(c["type"] == "set_transform" for c in commands(html))
    v.close()


def test_show_with_a_frozen_server_times_out_once(softhand_finger):
    v = ForceViewer(softhand_finger, timeout=0.3)
    pid = v._server.process.pid
    try:
        import os

        os.kill(pid, signal.SIGSTOP)
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            assert _returns_within(lambda: [v.show(Q, FORCES) for _ in range(3)], 20)
        assert [w.category for w in caught] == [ViewerWarning]
        assert "did not answer within 0.3 s" in str(caught[0].message)
    finally:
        import os

        os.kill(pid, signal.SIGCONT)
        v.close()


# ---------------------------------------------------------------------- command line
def test_view_command_writes_a_page_without_a_server(tmp_path, capsys):
    out = tmp_path / "page.html"
    assert cli_main(["view", "--model", str(URDF), "--no-serve", "--out", str(out)]) == 0
    assert "wrote" in capsys.readouterr().out
    assert external_loads(out.read_text()) == []


def test_view_command_replays_a_forces_file(tmp_path, capsys):
    theta = np.linspace(0.1, 1.0, 6)[:, None] * np.radians([31.94, 41.87, 59.33])
    lam = np.linspace(0.0, 1.0, 6)[:, None] * FORCES
    rows = np.column_stack([np.arange(6) * 0.02, theta, lam])
    header = "time [s],theta1 [rad],theta2 [rad],theta3 [rad],lambda1 [N],lambda2 [N],lambda3 [N]"
    log = tmp_path / "forces.csv"
    log.write_text(header + "\n" + "\n".join(",".join(f"{v:.12g}" for v in r) for r in rows))
    out = tmp_path / "replay.html"
    code = cli_main(
        ["view", "--model", str(URDF), "--log", str(log), "--no-serve", "--out", str(out)]
    )
    assert code == 0
    assert "6 frames, 0.02 s apart" in capsys.readouterr().out
    anims = [c for c in commands(out.read_text()) if c["type"] == "set_animation"]
    assert len(anims) == 1
    assert anims[0]["animations"][0]["clip"]["fps"] == pytest.approx(50.0)


def test_view_command_errors_name_the_fix(tmp_path, capsys):
    assert cli_main(["view", "--model", str(URDF), "--no-serve"]) == 2
    assert "--out" in capsys.readouterr().err
    bad = tmp_path / "bad.csv"
    bad.write_text("time [s],theta1 [rad]\n0,0.1\n")
    assert (
        cli_main(["view", "--model", str(URDF), "--log", str(bad), "--no-serve", "--out", "x"])
        == 2
    )
    assert "model file" in capsys.readouterr().err


def test_bad_port_values_are_rejected():
    for port in (0, 70000, "7000", 7000.0, True):
        with pytest.raises(hm.ViewerError, match="port must be an integer"):
            MeshcatServer(port=port)


def test_bad_host_is_a_viewer_error_naming_it():
    with pytest.raises(hm.ViewerError, match=r"host '192\.0\.2\.1'.*address of this machine"):
        MeshcatServer("192.0.2.1")  # TEST-NET-1: never an address of this machine


def test_the_hand_class_is_drawn_with_its_own_configuration():
    hand_mod = pytest.importorskip("handmodel.model.hand")
    urdf = REPO / "urdf" / "softhand_gripper.urdf"
    if not urdf.is_file():
        pytest.skip(f"{urdf} not found")
    hand = hand_mod.Hand.from_urdf(urdf)
    v = ForceViewer(hand, serve=False)
    q = {n: 0.5 * (f.lower + f.upper) for n, f in hand.fingers.items()}
    v.show(q, {n: np.full(f.m, 0.3) for n, f in hand.fingers.items()})
    for name, f in hand.fingers.items():
        origins = f.kinematics(q[name])[0][0]
        for k, link in enumerate(f.phalanges):
            np.testing.assert_allclose(
                transform(v, f"{ROOT}/links/{link}")[:3, 3], origins[k], atol=1e-12
            )
    v.close()


def test_demo_page_serves_live_then_stops(tmp_path):
    from handmodel.paper import demo
    from handmodel.viz import demo_page

    page, url = demo_page(demo.run(), tmp_path / "demo.html")
    assert page.is_file() and external_loads(page.read_text()) == []
    assert url.startswith("http://127.0.0.1:")
    port = int(url.rsplit(":", 1)[1].split("/")[0])
    assert not _can_connect("127.0.0.1", port)


def test_view_command_serves_live_and_exits_by_itself(capsys):
    assert cli_main(["view", "--model", str(URDF), "--hold", "0"]) == 0
    out = capsys.readouterr().out
    assert re.search(r"live view: http://127\.0\.0\.1:\d+/[\w-]+/static/", out)


def test_view_command_reads_a_model_file(tmp_path):
    toml = REPO / "urdf" / "softhand_finger.toml"
    if not toml.is_file():
        pytest.skip(f"{toml} not found")
    out = tmp_path / "page.html"
    assert cli_main(["view", "--model", str(toml), "--no-serve", "--out", str(out)]) == 0
    names = {c["path"] for c in commands(out.read_text())}
    assert f"{ROOT}/links/softhand_finger_distal_link" in names


def test_view_command_estimates_a_sensor_log_first(tmp_path, capsys):
    """A log with encoders and tendon force: the forces shown are the model's estimate."""
    toml = REPO / "urdf" / "softhand_finger.toml"
    if not toml.is_file():
        pytest.skip(f"{toml} not found")
    pytest.importorskip("handmodel.sensing.chain")
    theta = np.radians([31.94, 41.87, 59.33])
    rows = [[0.01 * i, 8.0, *theta] for i in range(3)]
    header = "time [s],force [N],theta1 [rad],theta2 [rad],theta3 [rad]"
    log = tmp_path / "sensors.csv"
    log.write_text(header + "\n" + "\n".join(",".join(f"{v:.12g}" for v in r) for r in rows))
    out = tmp_path / "page.html"
    args = ["view", "--model", str(toml), "--log", str(log), "--no-serve", "--out", str(out)]
    assert cli_main(args) == 0
    (anim,) = [c for c in commands(out.read_text()) if c["type"] == "set_animation"]
    clips = {a["path"]: a["clip"] for a in anim["animations"]}
    finger = hm.Finger.from_urdf(URDF)
    est = hm.ContactEstimator(finger, softhand.DEFAULTS.ligament(), softhand.DEFAULTS.r)
    lam = est.estimate(finger.from_relative_angles(theta), 8.0, g=(0, 0, -9.81)).forces
    scale = {t["name"]: t for t in clips[f"{ROOT}/forces/softhand_finger/0/estimated"]["tracks"]}
    lengths = [k["value"][1] for k in scale[".scale"]["keys"]]
    style_scale = ArrowStyle().scale
    np.testing.assert_allclose(lengths, style_scale * lam[0], rtol=1e-9)


def test_server_exits_when_the_process_that_started_it_dies():
    import sys
    import time

    code = (
        "import os, sys\n"
        "from handmodel.viz.server import MeshcatServer\n"
        "s = MeshcatServer()\n"
        "print(s.process.pid, s.port, flush=True)\n"
        "os._exit(0)  # no atexit, no close(): an abrupt death\n"
    )
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, timeout=60, check=True
    ).stdout
    pid, port = (int(v) for v in out.split())
    deadline = time.monotonic() + 15
    while time.monotonic() < deadline and _can_connect("127.0.0.1", port):
        time.sleep(0.2)
    assert not _can_connect("127.0.0.1", port), f"orphaned server {pid} still on {port}"


def test_show_after_animate_removes_the_animation(offline, softhand_finger):
    import umsgpack

    qs = np.linspace(0.2, 1.0, 4)[:, None] * Q
    offline.animate(qs, np.linspace(0.0, 1.0, 4)[:, None] * FORCES, dt=0.1)
    assert umsgpack.unpackb(node(offline, "/").animation)["animations"] != []
    offline.show(Q, [0.0, 0.9, 0.0])
    assert umsgpack.unpackb(node(offline, "/").animation)["animations"] == []
    name = softhand_finger.name
    shown = {
        (k, lv)
        for k in range(3)
        for lv in range(8)
        if prop(offline, f"{ROOT}/forces/{name}/{k}/estimated/level{lv}", "visible")
    }
    assert shown == {(1, 7)}


# ---------------------------------------------------------------------- typed input
def test_only_a_finger_or_a_hand_is_drawn(softhand_finger):
    for wrong in (object(), SimpleNamespace(fingers={"a": softhand_finger}), [softhand_finger]):
        with pytest.raises(hm.ViewerError, match=r"handmodel\.Finger or a handmodel\.Hand"):
            ForceViewer(wrong, serve=False)


def test_a_located_estimate_is_drawn_where_it_says(offline, softhand_finger, monkeypatch):
    est = hm.ContactEstimator(
        softhand_finger, softhand.DEFAULTS.ligament(), softhand.DEFAULTS.r, "located", friction=0.5
    ).estimate(Q, 8.0, g=(0, 0, -9.81))
    moved = np.linalg.norm(est.points - softhand_finger.contact_points(Q), axis=-1)
    tangential = np.linalg.norm(est.vectors - est.forces[:, None] * est.directions, axis=-1)
    assert moved.max() > 1e-3 and tangential.max() > 1e-6  # not the finger's own contacts

    def recomputed(*args, **kwargs):
        raise AssertionError("the viewer re-evaluated the contacts an Estimate carries")

    monkeypatch.setattr(softhand_finger, "contact_frames", recomputed)
    offline.show(Q, est)
    s = offline.style
    for k in np.flatnonzero(est.forces > 0):
        T = transform(offline, f"{ROOT}/forces/{softhand_finger.name}/{k}/estimated")
        np.testing.assert_allclose(T @ [0, 0, 0, 1], [*est.points[k], 1], atol=1e-12)
        tip = est.points[k] + s.scale * est.vectors[k]
        np.testing.assert_allclose(T @ [0, 1, 0, 1], [*tip, 1], atol=1e-12)


def test_a_hand_estimate_is_drawn_per_finger():
    fa, _ = _two_finger_robot()
    hand = hm.Hand.from_description(fa.robot)
    q = np.r_[Q, 0.3, 0.6]
    lam = {"a": np.array([0.4, 0.1, 0.3]), "b": np.array([0.2, 0.5])}
    tr = hand.transmission(0.004)
    A, qs = hand.reduced_jacobians(q), hand.split_q(q)
    need = {k: A[k] @ lam[k] for k in hand.fingers}
    f = 2.0 * max(np.max(need[k] / tr[k].r) for k in hand.fingers)
    springs = {k: hm.LinearSpring((tr[k].r * f - need[k]) / qs[k]) for k in hand.fingers}
    est = hm.HandEstimator(hand, springs, tr).estimate(q, f)
    v = ForceViewer(hand, serve=False)
    v.show(q, est)
    for name, k in (("a", 2), ("b", 1)):
        e = est[name]
        T = transform(v, f"{ROOT}/forces/{name}/{k}/estimated")
        tip = e.points[k] + v.style.scale * e.vectors[k]
        np.testing.assert_allclose(T @ [0, 1, 0, 1], [*tip, 1], atol=1e-12)
    with pytest.raises(hm.InputError, match="HandEstimate"):
        v.show(q, est["a"])  # one finger's Estimate for a whole hand
    v.close()


def test_force_frame_normalises_vectors_and_validates():
    from handmodel.viz.forces import ForceFrame

    pts = np.zeros((2, 3))
    normals = np.array([[0.0, 0.0, 1.0], [1.0, 0.0, 0.0]])
    fr = ForceFrame.from_vectors(pts, normals, [[0.0, 3.0, 4.0], [0.0, 0.0, 0.0]], std=[0.1, 0])
    np.testing.assert_allclose(fr.forces, [5.0, 0.0])
    np.testing.assert_allclose(fr.directions, [[0.0, 0.6, 0.8], [1.0, 0.0, 0.0]])
    np.testing.assert_allclose(fr.vectors, [[0.0, 3.0, 4.0], [0.0, 0.0, 0.0]])
    assert fr.m == 2 and fr.true is None
    with pytest.raises(hm.InputError, match="std"):
        ForceFrame(pts, normals, [1.0, 2.0], normals, std=[0.1, -0.1])
    with pytest.raises(hm.InputError, match="points"):
        ForceFrame(np.zeros((3, 3)), normals, [1.0, 2.0], normals)
    with pytest.raises(hm.InputError, match="forces"):
        ForceFrame(pts, normals, [1.0, np.inf], normals)


def test_one_arrow_state_for_the_live_view_and_animations():
    from handmodel.viz.arrows import ArrowState

    s = ArrowStyle(max_force=1.0, levels=4)
    p, d = np.zeros(3), np.array([0.0, 0.0, 1.0])
    live = ArrowState(s)  # everything starts hidden: only what becomes visible changes
    changes = live.update("x", p, d, 0.6)
    assert [(c.node, c.visible) for c in changes if c.visible is not None] == [
        ("estimated/level2", True)
    ]
    (arrow,) = [c for c in changes if c.node == "estimated"]
    np.testing.assert_allclose(arrow.matrix(), arrow_matrix(p, d, s.length(0.6)))
    assert [c.node for c in live.update("x", p, d, 0.6)] == ["estimated"]  # moved only
    replay = ArrowState(s, level=None, true=None, error=None)  # unknown: all set at once
    vis = {c.node: c.visible for c in replay.update("x", p, d, 0.0) if c.visible is not None}
    assert vis == {
        **{f"estimated/level{k}": False for k in range(4)},
        "error": False,
        "true": False,
    }


def test_save_html_writes_atomically(offline, tmp_path):
    offline.show(Q, FORCES)
    (tmp_path / "page.html").mkdir()
    with pytest.raises(hm.OutputError, match="directory"):
        offline.save_html(tmp_path / "page.html")
    assert "MeshCat.Viewer" in offline.save_html(tmp_path / "ok.html").read_text()
