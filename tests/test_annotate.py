"""annotate/: the API (bad requests, concurrent saves, writes confined to the dataset) and both tools end to end
in headless Chromium (Debian's chromium + chromium-driver, driven by Selenium)."""

import json
import socket
import threading
import time
import urllib.error
import urllib.request
from pathlib import Path

import numpy as np
import pytest

from annotate.server import front_end_problem, serve
from shelftote import bop, images
from shelftote.atomic import atomic_dir
from shelftote.catalog import Catalog
from shelftote.convert import write_models
from tests.helpers import tiny_scene

pytestmark = pytest.mark.skipif(front_end_problem() is not None, reason=str(front_end_problem()))


def _dataset(tmp_path):
    root = tmp_path / "ds"
    with atomic_dir(root) as tmp:
        sc = tiny_scene(0, w=160, h=120)
        bop.write_scene(tmp / "test" / "000000", sc)
        write_models(tmp / "models", Catalog(), [8, 22, 29])
        bop.write_dataset_info(tmp, "tiny", ["test"])
    return root


def _arc_folder(tmp_path):
    root = tmp_path / "arc"
    for sub in ("color-input", "heightmap-color"):
        (root / sub).mkdir(parents=True)
    rng = np.random.default_rng(0)
    images.write_color(root / "color-input" / "s0.png", rng.integers(0, 255, (240, 320, 3), dtype=np.uint8))
    images.write_color(root / "heightmap-color" / "h0.png", rng.integers(0, 255, (224, 320, 3), dtype=np.uint8))
    return root


@pytest.fixture
def server(tmp_path):
    started = []

    def start(root):
        httpd = serve(root, "127.0.0.1", 0)
        started.append(httpd)
        return f"http://127.0.0.1:{httpd.server_address[1]}"

    yield start
    for h in started:
        h.shutdown()
        h.server_close()


def _token(base):
    with urllib.request.urlopen(f"{base}/api/info", timeout=10) as r:
        return json.loads(r.read())["token"]


def _req(url, body=None, raw=None, headers=None):
    data = raw if raw is not None else (None if body is None else json.dumps(body).encode())
    base = "/".join(url.split("/")[:3])
    h = {"Content-Type": "application/json", "X-Shelftote-Token": _token(base)} if data is not None else {}
    req = urllib.request.Request(url, data=data, method="POST" if data is not None else "GET",
                                 headers={**h, **(headers or {})})
    try:
        with urllib.request.urlopen(req, timeout=10) as r:
            return r.status, r.read()
    except urllib.error.HTTPError as e:
        return e.code, e.read()


def test_bad_requests_get_4xx(tmp_path, server):
    base = server(_dataset(tmp_path))
    cases = [
        (f"{base}/api/scene/test/7", None, 404, "no scene 7"),
        (f"{base}/api/scene/test/0/pose", {"index": 0, "obj_to_world": [[2, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]]}, 400, "not a rigid"),
        (f"{base}/api/scene/test/0/pose", {"index": 9, "obj_to_world": np.eye(4).tolist()}, 400, "out of range"),
        (f"{base}/api/scene/test/0/pose", {"obj_to_world": np.eye(4).tolist()}, 400, "integer 'index'"),
        (f"{base}/api/scene/test/0/undo", {}, 409, "nothing to undo"),
        (f"{base}/api/affordance", None, 404, "no ARC affordance"),
        (f"{base}/files/dataset_info.json/../../../etc/passwd", None, 404, "not a servable file"),
        (f"{base}/nope", None, 404, "no such endpoint"),
    ]
    for url, body, status, msg in cases:
        code, out = _req(url, body)
        assert code == status and msg in json.loads(out)["error"], (url, code, out)
    code, out = _req(f"{base}/api/scene/test/0/pose", raw=b"{not json")
    assert code == 400 and "not JSON" in json.loads(out)["error"]
    # a raw request with .. in the path reaches the file check, not the disk
    s = socket.create_connection(("127.0.0.1", int(base.rsplit(":", 1)[1])))
    s.sendall(b"GET /files/../../etc/passwd HTTP/1.0\r\n\r\n")
    resp = s.recv(4096).decode()
    s.close()
    assert resp.startswith("HTTP/1.0 404") and "root:" not in resp


def test_cross_site_writes_are_refused(tmp_path, server):
    root = _dataset(tmp_path)
    base = server(root)
    before = (root / "test" / "000000" / "scene_gt.json").read_bytes()
    url = f"{base}/api/scene/test/0/pose"
    body = json.dumps({"index": 0, "obj_to_world": np.eye(4).tolist()}).encode()
    port = base.rsplit(":", 1)[1]
    cases = [({"Origin": "http://evil.example"}, 403, "cross-site"),
             ({"Content-Type": "text/plain"}, 415, "application/json"),
             ({"X-Shelftote-Token": "guess"}, 403, "X-Shelftote-Token"),
             ({"Host": f"evil.example:{port}"}, 403, "unknown Host")]
    for headers, status, msg in cases:
        code, out = _req(url, raw=body, headers=headers)
        assert code == status and msg in json.loads(out)["error"], (headers, code, out)
    code, out = _req(url, {"index": True, "obj_to_world": np.eye(4).tolist()})  # true is not index 1
    assert code == 400 and "integer 'index'" in json.loads(out)["error"]
    assert (root / "test" / "000000" / "scene_gt.json").read_bytes() == before
    # a negative Content-Length gets an answer, not a hang
    s = socket.create_connection(("127.0.0.1", int(port)), timeout=10)
    s.sendall(f"POST /api/scene/test/0/undo HTTP/1.0\r\nHost: 127.0.0.1:{port}\r\nContent-Type: application/json\r\n"
              f"X-Shelftote-Token: {_token(base)}\r\nContent-Length: -1\r\n\r\n".encode())
    resp = b""
    while chunk := s.recv(4096):  # headers and body may come in separate packets: read until the server closes
        resp += chunk
    s.close()
    resp = resp.decode()
    assert resp.startswith("HTTP/1.0 400") and "negative" in resp
    # the page's own requests still work
    code, out = _req(url, {"index": 0, "obj_to_world": np.eye(4).tolist()}, headers={"Origin": base})
    assert code == 200, out


def test_symlinks_never_lead_writes_out_of_the_dataset(tmp_path, server):
    outside = tmp_path / "outside"
    outside.mkdir()
    root = _dataset(tmp_path / "ds")
    scene = root / "test" / "000000"
    (scene / "annotations").symlink_to(outside, target_is_directory=True)
    before = (scene / "scene_info.json").read_bytes()
    base = server(root)
    code, out = _req(f"{base}/api/scene/test/0/pose", {"index": 0, "obj_to_world": np.eye(4).tolist()})
    assert code == 403 and "outside the dataset" in json.loads(out)["error"]
    assert (scene / "scene_info.json").read_bytes() == before  # nothing half-saved
    arc = _arc_folder(tmp_path / "a")
    (arc / "label").symlink_to(outside, target_is_directory=True)
    base = server(arc)
    code, out = _req(f"{base}/api/affordance/suction/s0", {"strokes": [{"x": 5, "y": 5, "radius": 3,
                                                                         "label": "positive"}]})
    assert code == 403 and "outside the dataset" in json.loads(out)["error"]
    assert list(outside.iterdir()) == []


def test_a_save_cut_off_is_finished_at_start_up_and_partials_cleaned(tmp_path):
    from annotate import store

    root = _dataset(tmp_path)
    st = store.SceneStore(root)
    d = root / "test" / "000000"
    T = np.eye(4)
    T[:3, 3] = [0.1, 0.2, 0.3]
    st.set_pose("test", 0, 0, T.tolist())
    # a second save killed after its journal was written and one of its files renamed
    info = json.loads((d / "scene_info.json").read_text())
    T2 = T.copy()
    T2[0, 3] = 0.5
    files = st._apply(d, info, 1, T2.tolist()) | {store.SAVED[2]: (d / store.SAVED[2]).read_text() + "{}\n"}
    with open(d / store.JOURNAL, "w") as f:
        json.dump(files, f)
    (d / "scene_gt.json").write_text(files["scene_gt.json"])
    (d / ".scene_info.json.123.partial").write_text("half")
    store.SceneStore(root)  # start-up: the journal is replayed
    assert not (d / store.JOURNAL).exists() and not list(d.glob(".*.partial"))
    info = json.loads((d / "scene_info.json").read_text())
    assert info["objects"][1]["obj_to_world"] == T2.tolist()
    gt = json.loads((d / "scene_gt.json").read_text())
    assert all(len(v) == sum(o.get("obj_to_world") is not None for o in info["objects"]) for v in gt.values())
    assert len((d / store.SAVED[2]).read_text().splitlines()) == 2


def test_malformed_bodies_get_an_answer(tmp_path, server):
    base = server(_dataset(tmp_path))
    url = f"{base}/api/scene/test/0/pose"
    for body in ({"index": 0, "obj_to_world": "x"}, {"index": 0, "obj_to_world": [[1, 2], [3]]},
                 {"index": 0, "obj_to_world": None}, {"index": 0, "obj_to_world": {"a": 1}}, {"index": 0},
                 {"index": -1, "obj_to_world": np.eye(4).tolist()}, {"index": 2 ** 70, "obj_to_world": np.eye(4).tolist()}):
        code, out = _req(url, body)
        assert 400 <= code < 500 and "error" in json.loads(out), (body, code, out)
    for raw in (b"[1, 2]", b"null", b"\xff\xfe", b"{" * 100000):
        code, out = _req(url, raw=raw)
        assert 400 <= code < 500 and "error" in json.loads(out), (raw[:10], code, out)


def test_hostile_bodies_and_strokes_get_4xx_without_python_text(tmp_path, server):
    base = server(_arc_folder(tmp_path))
    code, out = _req(f"{base}/api/affordance/suction/s0", raw=b"[" * 200000 + b"]" * 200000)
    assert code == 400 and "nested too deeply" in json.loads(out)["error"]
    for stroke, what in (({"x": 5, "y": 5, "radius": 1e30, "label": "positive"}, "radius"),
                         ({"x": 1e30, "y": 5, "radius": 3, "label": "positive"}, "outside"),
                         ({"x": 5, "y": 5, "radius": 0, "label": "positive"}, "radius")):
        code, out = _req(f"{base}/api/affordance/suction/s0", {"strokes": [stroke]})
        err = json.loads(out)["error"]
        assert code == 400 and what in err and "Error" not in err, (stroke, code, err)
    for extra, what in (({"length": 1e30}, "length"), ({"width": -1}, "width"), ({"length": "x"}, "length")):
        stroke = {"x": 5, "y": 5, "angle_deg": 0, "label": "positive", **extra}
        code, out = _req(f"{base}/api/affordance/grasp/h0", {"strokes": [stroke]})
        err = json.loads(out)["error"]
        assert code == 400 and what in err and "Error" not in err, (extra, code, err)


def test_a_damaged_scene_info_is_named_in_one_line(tmp_path, server):
    root = _dataset(tmp_path)
    (root / "test" / "000000" / "scene_info.json").write_text('{"objects": []}')
    base = server(root)
    code, out = _req(f"{base}/api/scenes")
    err = json.loads(out)["error"]
    assert code == 500 and "scene_info.json" in err and "environment" in err and "KeyError" not in err


def test_two_clients_saving_at_once_never_corrupt(tmp_path, server):
    root = _dataset(tmp_path)
    base = server(root)
    errors = []

    def client(k):
        for i in range(15):
            T = np.eye(4)
            T[:3, 3] = [0.001 * i, 0.01 * k, 0.5]
            code, out = _req(f"{base}/api/scene/test/0/pose", {"index": k, "obj_to_world": T.tolist()})
            if code != 200:
                errors.append(out)

    threads = [threading.Thread(target=client, args=(k,)) for k in (0, 1)]
    [t.start() for t in threads]
    [t.join() for t in threads]
    assert not errors
    d = root / "test" / "000000"
    info = json.loads((d / "scene_info.json").read_text())
    gt = json.loads((d / "scene_gt.json").read_text())
    hist = (d / "annotations" / "history.jsonl").read_text().splitlines()
    assert len(hist) == 30 and all(json.loads(h) for h in hist)
    assert np.allclose(np.array(info["objects"][0]["obj_to_world"])[:3, 3], [0.014, 0.0, 0.5])
    assert np.allclose(np.array(info["objects"][1]["obj_to_world"])[:3, 3], [0.014, 0.01, 0.5])
    assert len(gt["0"]) == 2
    assert not list(d.rglob("*.partial"))
    # the dataset still reads, with the new poses
    sc = bop.Dataset(root).scene("test", 0)
    assert np.allclose(sc.objects[1].obj_to_world[:3, 3], [0.014, 0.01, 0.5])


@pytest.fixture
def browser():
    if not Path("/usr/bin/chromium").exists() or not Path("/usr/bin/chromedriver").exists():
        pytest.skip("Debian packages chromium and chromium-driver are not installed")
    webdriver = pytest.importorskip("selenium.webdriver")
    from selenium.webdriver.chrome.service import Service

    o = webdriver.ChromeOptions()
    for a in ("--headless=new", "--no-sandbox", "--disable-gpu", "--use-angle=swiftshader", "--enable-unsafe-swiftshader",
              "--disable-background-networking", "--disable-component-update", "--disable-sync", "--no-first-run",
              "--disable-quic", "--window-size=1100,1000"):
        o.add_argument(a)
    o.binary_location = "/usr/bin/chromium"
    d = webdriver.Chrome(service=Service("/usr/bin/chromedriver"), options=o)
    yield d
    d.quit()


def _ready(d, url):
    d.get(url)
    for _ in range(200):
        if d.execute_script("return document.body.dataset.ready"):
            break
        time.sleep(0.05)
    assert d.execute_script("return document.body.dataset.ready") == "1", d.get_log("browser")


def _wait_text(el, text, timeout=10):
    t = time.time()
    while text not in el.text and time.time() - t < timeout:
        time.sleep(0.05)
    assert text in el.text, el.text


def _overlay(url) -> np.ndarray:
    """An RGBA overlay PNG from the server, as H x W x 4 RGBA."""
    import cv2

    with urllib.request.urlopen(url, timeout=10) as r:
        bgra = cv2.imdecode(np.frombuffer(r.read(), np.uint8), cv2.IMREAD_UNCHANGED)
    return bgra[:, :, [2, 1, 0, 3]]


def _canvas_rgb(d, canvas_id) -> np.ndarray:
    w, h, data = d.execute_script(
        f"const c = document.getElementById('{canvas_id}'); const x = c.getContext('2d');"
        "return [c.width, c.height, Array.from(x.getImageData(0, 0, c.width, c.height).data)];")
    return np.array(data, np.uint8).reshape(h, w, 4)[:, :, :3]


def test_pose_annotator_draws_the_model_as_an_outlined_silhouette(tmp_path, server, browser):
    """The selected model's projection on the RGB view is a filled, outlined silhouette where the model is,
    the image untouched elsewhere."""
    from selenium.webdriver.common.by import By

    root = _dataset(tmp_path)
    _ready(browser, server(root))
    browser.find_element(By.CSS_SELECTOR, "#object-list input[value='0']").click()
    for _ in range(100):
        if int(browser.execute_script("return +(document.getElementById('view2d').dataset.faces || 0)")):
            break
        time.sleep(0.05)
    scene = bop.Dataset(root).scene("test", 0)
    fr = scene.frames[len(scene.frames) // 2]  # the view shown first
    shown = _canvas_rgb(browser, "view2d").astype(int)
    import cv2

    base = cv2.resize(fr.color, (640, 480), interpolation=cv2.INTER_LINEAR).astype(int)
    changed = np.abs(shown - base).sum(axis=2) > 40
    # where the object's centre projects, the silhouette's colour (magenta) is mixed in
    c = np.linalg.inv(fr.cam_to_world) @ scene.objects[0].obj_to_world[:, 3]
    K = fr.intrinsics.K
    u, v = int(K[0, 0] * c[0] / c[2] + K[0, 2]) * 4, int(K[1, 1] * c[1] / c[2] + K[1, 2]) * 4
    assert changed[v, u] and shown[v, u, 0] > base[v, u, 0] and shown[v, u, 2] > base[v, u, 2]
    white = (shown == 255).all(axis=2) & (base != 255).any(axis=2)
    assert white.sum() > 50  # the outline
    assert 0.002 < changed.mean() < 0.6  # a silhouette, not the whole image, not a few dots
    # the outline surrounds the fill: every outline pixel lies next to a filled one
    fill = changed & ~white
    near = cv2.dilate(fill.astype(np.uint8), np.ones((5, 5), np.uint8)) > 0
    assert near[white].mean() > 0.95


def test_pose_annotator_moves_and_saves(tmp_path, server, browser):
    from scipy.spatial.transform import Rotation
    from selenium.webdriver.common.by import By
    from selenium.webdriver.common.keys import Keys

    root = _dataset(tmp_path)
    before = np.array(json.loads((root / "test" / "000000" / "scene_info.json").read_text())["objects"][1]["obj_to_world"])
    _ready(browser, server(root))
    browser.find_element(By.CSS_SELECTOR, "#object-list input[value='1']").click()
    body = browser.find_element(By.TAG_NAME, "body")
    browser.execute_script("document.activeElement.blur()")
    body.send_keys(Keys.ARROW_RIGHT * 4 + Keys.PAGE_UP * 2 + "qqqqq")  # +2 cm x, +1 cm z, +10 degrees about z
    browser.find_element(By.ID, "save").click()
    _wait_text(browser.find_element(By.ID, "status"), "saved")
    info = json.loads((root / "test" / "000000" / "scene_info.json").read_text())
    after = np.array(info["objects"][1]["obj_to_world"])
    assert np.allclose(after[:3, 3] - before[:3, 3], [0.02, 0.0, 0.01], atol=1e-6)
    dR = Rotation.from_matrix(after[:3, :3] @ before[:3, :3].T)
    assert np.allclose(dR.as_rotvec(), [0, 0, np.deg2rad(10)], atol=1e-5)
    # per-image ground truth follows the world pose
    gt = json.loads((root / "test" / "000000" / "scene_gt.json").read_text())["0"][1]
    w2c = np.linalg.inv(bop.Dataset(root).scene("test", 0).frames[0].cam_to_world)
    assert np.allclose(np.array(gt["cam_t_m2c"]), (w2c @ after)[:3, 3] * 1000, atol=1e-3)
    browser.find_element(By.ID, "undo").click()
    _wait_text(browser.find_element(By.ID, "status"), "undone")
    restored = np.array(json.loads((root / "test" / "000000" / "scene_info.json").read_text())["objects"][1]["obj_to_world"])
    assert np.allclose(restored, before)


def test_affordance_painter_writes_arc_labels(tmp_path, server, browser):
    from selenium.webdriver.common.action_chains import ActionChains
    from selenium.webdriver.common.by import By

    root = _arc_folder(tmp_path)
    _ready(browser, server(root))
    canvas = browser.find_element(By.ID, "paint-canvas")
    body = browser.find_element(By.TAG_NAME, "body")

    def click_at(x, y):  # canvas pixel coordinates; the canvas is shown at its natural size
        w, h = canvas.size["width"], canvas.size["height"]
        ActionChains(browser).move_to_element_with_offset(canvas, x - w / 2, y - h / 2).click().perform()

    body.send_keys("1")
    click_at(100, 80)
    body.send_keys("2")
    click_at(250, 180)
    browser.find_element(By.ID, "paint-save").click()
    _wait_text(browser.find_element(By.ID, "paint-status"), "saved 2 strokes")
    lab = images.read_uint8(root / "label" / "s0.png")
    assert lab.shape == (240, 320)
    assert lab[80, 100] == 128 and lab[180, 250] == 0 and lab[10, 300] == 255
    assert set(np.unique(lab)) == {0, 128, 255}
    # the saved labels are shown over the image: green where positive, red where negative, clear elsewhere
    ov = _overlay(browser.current_url.rstrip("/") + "/api/affordance/suction/s0/labels")
    assert ov[80, 100, 1] > 150 and ov[80, 100, 3] > 0 and ov[180, 250, 0] > 200 and ov[180, 250, 3] > 0
    assert ov[10, 300, 3] == 0
    base = images.read_color(root / "color-input" / "s0.png").astype(float)
    a = ov[..., 3:] / 255.0
    want = base * (1 - a) + ov[..., :3] * a  # the overlay drawn over the image
    for _ in range(100):  # the overlay loads after the save
        shown = _canvas_rgb(browser, "paint-canvas").astype(float)
        if np.abs(shown[80, 100] - want[80, 100]).max() < 6:
            break
        time.sleep(0.05)
    for y, x in ((80, 100), (180, 250), (10, 300)):
        assert np.abs(shown[y, x] - want[y, x]).max() < 6, (y, x, shown[y, x], want[y, x])
    # grasp: turn the brush to 90 degrees (4 x 22.5), paint a positive grasp
    from selenium.webdriver.support.ui import Select

    Select(browser.find_element(By.ID, "item-select")).select_by_index(1)
    time.sleep(0.3)
    body.send_keys("1....")
    click_at(160, 112)
    browser.find_element(By.ID, "paint-save").click()
    _wait_text(browser.find_element(By.ID, "paint-status"), "saved 1 strokes")
    labs = [images.read_uint8(root / "label" / f"h0-{r:02d}.png") for r in range(16)]
    assert [int((l == 128).sum() > 0) for l in labs] == [1 if r in (4, 12) else 0 for r in range(16)]
    # the image centre is the rotation centre: the grasp's centre stays there in rotation 4's frame
    assert labs[4][112, 160] == 128
    ov = _overlay(browser.current_url.rstrip("/") + "/api/affordance/grasp/h0/labels")
    assert ov[112, 160, 1] > 150 and ov[112, 160, 3] > 0 and ov[5, 5, 3] == 0
    # back two steps to 45 degrees: horizontal after turning the image by -45, i.e. rotation 6 (and 14)
    body.send_keys(",,")
    time.sleep(0.3)  # the key presses handled before the click, also on a loaded machine
    click_at(160, 112)
    browser.find_element(By.ID, "paint-save").click()
    _wait_text(browser.find_element(By.ID, "paint-status"), "saved 1 strokes")
    labs = [images.read_uint8(root / "label" / f"h0-{r:02d}.png") for r in range(16)]
    assert [int((l == 128).sum() > 0) for l in labs] == [1 if r in (4, 6, 12, 14) else 0 for r in range(16)]
    # in rotation 6's frame the stroke is a horizontal band: wider than tall
    ys, xs = np.nonzero(labs[6] == 128)
    assert np.ptp(xs) > 2 * np.ptp(ys)


def test_listening_beyond_loopback_is_said(tmp_path):
    """--host 0.0.0.0 serves the dataset and takes label writes from every interface: a note says so."""
    import subprocess
    import sys

    from shelftote.catalog import Catalog
    from shelftote.convert import write_models
    from tests.helpers import tiny_scene

    if front_end_problem():
        pytest.skip(front_end_problem())
    with atomic_dir(tmp_path / "ds") as t:
        bop.write_scene(t / "test" / "000000", tiny_scene())
        write_models(t / "models", Catalog(), [8, 22, 29])
        bop.write_dataset_info(t, "tiny", ["test"])
    p = subprocess.Popen([sys.executable, "-m", "shelftote.cli", "annotate", str(tmp_path / "ds"), "--host", "0.0.0.0",
                          "--port", "0"], stderr=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
    try:
        line = p.stderr.readline()
    finally:
        p.kill()
        p.wait()
    assert "not loopback" in line and "write its labels" in line
