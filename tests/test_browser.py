"""The web page in a real browser: Debian's chromium driven by Playwright, against a real service on 127.0.0.1.

Screenshots go to tests/screenshots/ (ignored by git) for a person to look at.
"""

from __future__ import annotations

import io
import math
import os

import httpx
import numpy as np
import pytest

from test_service import Server, upload_lot

sync_api = pytest.importorskip("playwright.sync_api", reason="playwright is a test dependency (pip install -e '.[test]')")
CHROMIUM = "/usr/bin/chromium"
pytestmark = pytest.mark.skipif(not os.path.exists(CHROMIUM),
                                reason="needs Debian's chromium at /usr/bin/chromium (apt-get install chromium; "
                                       ".ci/run installs it)")
SHOTS = os.path.join(os.path.dirname(os.path.abspath(__file__)), "screenshots")
CAR = {"model": "reeds-shepp", "turning_radius": "2.5", "length": "3.6", "width": "1.6", "rear": "0.7"}


@pytest.fixture(scope="module")
def service(tmp_path_factory):
    srv = Server(db=str(tmp_path_factory.mktemp("db") / "w.db"), workers=2)
    with srv.client() as c:
        assert upload_lot(c).status_code == 201
    yield srv
    srv.stop()


@pytest.fixture(scope="module")
def browser():
    with sync_api.sync_playwright() as p:
        b = p.chromium.launch(executable_path=CHROMIUM, headless=True, args=["--disable-gpu", "--disable-dev-shm-usage"])
        yield b
        b.close()


class Page:
    """A page of the service with its console errors and every URL it requested recorded."""

    def __init__(self, browser, url: str):
        self.url = url
        self.context = browser.new_context(viewport={"width": 1400, "height": 950})
        self.page = self.context.new_page()
        self.errors: list[str] = []
        self.requests: list[str] = []
        self.page.on("console", lambda m: self.errors.append(f"{m.type}: {m.text}") if m.type == "error" else None)
        self.page.on("pageerror", lambda e: self.errors.append(f"page error: {e}"))
        self.page.on("request", lambda r: self.requests.append(r.url))

    def check_clean(self):
        assert self.errors == []
        outside = [u for u in self.requests if not (u.startswith(self.url + "/") or u.startswith(("blob:", "data:")))]
        assert outside == [], "requests left 127.0.0.1"

    def shot(self, name: str) -> np.ndarray:
        from PIL import Image

        os.makedirs(SHOTS, exist_ok=True)
        data = self.page.screenshot(path=os.path.join(SHOTS, name + ".png"))
        return np.asarray(Image.open(io.BytesIO(data)).convert("RGB")).astype(int)

    def canvas_point(self, x: float, y: float) -> tuple[float, float]:
        """Page pixels of the map point (x, y) m."""
        box = self.page.locator("[data-testid=map-canvas]").bounding_box()
        sx, sy = self.page.evaluate(f"() => wheelplan.toScreen({x}, {y})")
        return box["x"] + sx, box["y"] + sy

    def drag_pose(self, x: float, y: float, theta: float, pixels: float = 50.0) -> None:
        """Press at (x, y) m, drag towards the heading theta (rad), release."""
        px, py = self.canvas_point(x, y)
        self.page.mouse.move(px, py)
        self.page.mouse.down()
        self.page.mouse.move(px + pixels * math.cos(theta), py - pixels * math.sin(theta), steps=6)
        self.page.mouse.up()

    def set(self, testid: str, value: str) -> None:
        self.page.fill(f"[data-testid={testid}]", value)
        self.page.dispatch_event(f"[data-testid={testid}]", "change")

    def pick_map(self, name: str) -> None:
        self.page.locator("[data-testid=map-list] li", has_text=name).first.click()
        self.page.wait_for_function("() => wheelplan.mapShown()")

    def plan(self, planner: str, time_limit: str = "2") -> str:
        self.page.select_option("[data-testid=planner]", planner)
        self.set("time-limit", time_limit)
        self.page.evaluate("() => { document.querySelector('[data-testid=plan-status]').dataset.outcome = ''; }")
        self.page.click("[data-testid=plan-button]")
        self.page.wait_for_function("() => document.querySelector('[data-testid=plan-status]').dataset.outcome",
                                    timeout=90_000)
        return self.page.get_attribute("[data-testid=plan-status]", "data-outcome")

    def close(self):
        self.context.close()


@pytest.fixture
def lot_page(service, browser):
    """The page with the example lot shown and the README's car in the robot form."""
    pg = Page(browser, service.url)
    try:
        pg.page.goto(service.url + "/")
        pg.page.wait_for_selector("[data-testid=map-list] li")
        pg.pick_map("parking_lot")
        set_car(pg)
        yield pg
    finally:
        pg.close()


def set_poses(pg: Page, start, goal) -> None:
    """Start and goal typed in (x m, y m, theta deg)."""
    for name, pose in (("start", start), ("goal", goal)):
        for k, v in zip(("x", "y", "theta"), pose):
            pg.set(f"{name}-{k}", str(v))


def set_car(pg: Page) -> None:
    pg.page.select_option("[data-testid=robot-model]", CAR["model"])
    pg.set("param-turning_radius", CAR["turning_radius"])
    pg.page.select_option("[data-testid=fp-type]", "box")
    for k in ("length", "width", "rear"):
        pg.set("fp-" + k, CAR[k])


def test_plan_on_the_example_map_by_mouse_with_rrtconnect_and_the_lattice_then_drive_it(service, lot_page):
    pg = lot_page
    # the robot form is the registry's: every model, each parameter an input with its default
    models = pg.page.eval_on_selector_all("[data-testid=robot-model] option", "os => os.map(o => o.value)")
    assert set(models) >= {"dubins", "reeds-shepp", "diff-drive", "omni"}
    pg.drag_pose(1.8, 8.0, 0.0)
    pg.drag_pose(15.85, 1.5, math.pi / 2)
    got = [float(pg.page.input_value(f"[data-testid={k}]"))
           for k in ("start-x", "start-y", "start-theta", "goal-x", "goal-y", "goal-theta")]
    for a, b, tol in zip(got, (1.8, 8.0, 0.0, 15.85, 1.5, 90.0), (0.1, 0.1, 3, 0.1, 0.1, 3)):
        assert abs(a - b) < tol
    set_poses(pg, (1.8, 8.0, 0), (15.85, 1.5, 90))
    before = pg.shot("1-start-and-goal")
    for planner, name in (("RRTConnect", "2-rrtconnect"), ("lattice", "3-lattice")):
        assert pg.plan(planner) == "exact"
        pid = pg.page.evaluate("() => wheelplan.planId()")
        doc = httpx.get(f"{service.url}/v1/plans/{pid}", timeout=30).json()
        assert doc["status"] == "exact" and doc["planner"] == planner
        # the stats show the service's figures
        assert float(pg.page.text_content("[data-testid=plan-cost]")) == pytest.approx(doc["cost"], abs=1e-3)
        assert "Path found" in pg.page.text_content("[data-testid=plan-status]")
        after = pg.shot(name)
        # the path is drawn: the pixels along it changed colour (away from start and goal, drawn before)
        poses = np.array(doc["poses"])
        inner = poses[(np.hypot(poses[:, 0] - 1.8, poses[:, 1] - 8.0) > 4.0)
                      & (np.hypot(poses[:, 0] - 15.85, poses[:, 1] - 1.5) > 4.0)][::5]
        assert len(inner) > 5
        changed = 0
        for x, y, _ in inner:
            px, py = (round(v) for v in pg.canvas_point(x, y))
            patch_b, patch_a = before[py - 1:py + 2, px - 1:px + 2], after[py - 1:py + 2, px - 1:px + 2]
            changed += np.abs(patch_b - patch_a).sum(axis=2).max() > 60
        assert changed >= 0.8 * len(inner)
    # drive it: play, and the time and the robot move
    pg.page.click("[data-testid=anim-play]")
    pg.page.wait_for_function("() => parseFloat(document.querySelector('[data-testid=anim-time]')"
                              ".textContent.slice(4)) > 1.0")
    assert int(pg.page.input_value("[data-testid=anim-scrub]")) > 0
    pg.shot("4-driving")
    pg.page.click("[data-testid=anim-play]")  # pause
    pg.page.fill("[data-testid=anim-scrub]", "500")
    pg.page.dispatch_event("[data-testid=anim-scrub]", "input")
    t = float(pg.page.text_content("[data-testid=anim-time]").split()[2])
    assert t == pytest.approx(0.5 * doc["trajectory"]["duration"], abs=0.05)
    # the history lists both plans; clicking one shows it
    items = pg.page.locator("[data-testid=history] li")
    assert items.count() >= 2
    items.nth(1).click()
    pg.page.wait_for_function("() => document.querySelector('[data-testid=plan-stats]').textContent.includes"
                              "('RRTConnect')")
    pg.check_clean()


def test_a_failed_plan_shows_its_reason_in_words(lot_page):
    pg = lot_page
    set_poses(pg, (1.8, 8.0, 0), (12.0, 8.2, 0))  # the goal on the central block
    assert pg.plan("lattice", "1") == "invalid_goal"
    text = pg.page.text_content("[data-testid=plan-status]")
    assert "collides at the goal" in text and len(text) > 40  # the words and the service's reason
    pg.shot("5-failed")
    pg.check_clean()


def test_upload_a_map_by_the_file_input_and_plan_on_it(service, browser, tmp_path):
    from PIL import Image

    img = np.full((80, 100), 254, np.uint8)  # a 10 x 8 m room at 0.1 m with a wall part-way across
    img[[0, -1], :] = img[:, [0, -1]] = 0
    img[30:80, 48:52] = 0
    Image.fromarray(img).save(tmp_path / "room.pgm")
    (tmp_path / "room.yaml").write_text("image: room.pgm\nresolution: 0.1\norigin: [0.0, 0.0, 0.0]\nnegate: 0\n"
                                        "occupied_thresh: 0.65\nfree_thresh: 0.196\n")
    pg = Page(browser, service.url)
    try:
        pg.page.goto(service.url + "/")
        pg.page.wait_for_selector("[data-testid=map-list] li")
        pg.page.set_input_files("[data-testid=map-upload]", [str(tmp_path / "room.yaml"), str(tmp_path / "room.pgm")])
        pg.page.wait_for_selector("[data-testid=map-list] li.selected:has-text('room.yaml')")
        pg.page.wait_for_function("() => wheelplan.mapShown()")
        pg.page.select_option("[data-testid=robot-model]", "diff-drive")
        pg.page.select_option("[data-testid=fp-type]", "circle")
        pg.set("fp-radius", "0.3")
        pg.drag_pose(2.0, 2.0, 0.0)
        pg.drag_pose(8.0, 2.0, math.pi)
        assert pg.plan("lattice", "2") == "exact"
        assert float(pg.page.text_content("[data-testid=plan-cost]")) > 6.0 / 0.5  # around the wall, at 0.5 m/s
        pg.shot("6-uploaded")
        pg.check_clean()
    finally:
        pg.close()


def test_with_a_token_the_page_asks_once_and_the_docs_work_offline(tmp_path, browser):
    srv = Server(db=str(tmp_path / "t.db"), workers=1, token="s3cret")
    pg = Page(browser, srv.url)
    asked = []
    try:
        pg.page.on("dialog", lambda d: (asked.append(d.message), d.accept("s3cret")))
        pg.page.goto(srv.url + "/")
        pg.page.wait_for_function("() => document.querySelectorAll('[data-testid=robot-model] option').length > 0")
        assert len(asked) == 1 and "token" in asked[0]
        pg.page.reload()  # remembered: not asked again
        pg.page.wait_for_function("() => document.querySelectorAll('[data-testid=robot-model] option').length > 0")
        assert len(asked) == 1
        pg.page.goto(srv.url + "/docs")
        pg.page.wait_for_selector(".opblock-summary-path", timeout=30_000)
        paths = pg.page.eval_on_selector_all(".opblock-summary-path", "es => es.map(e => e.textContent)")
        assert any("/v1/plans" in p for p in paths)
        pg.shot("7-docs")
        pg.check_clean()
    finally:
        pg.close()
        srv.stop()


def test_the_form_is_remembered_and_a_running_plan_can_be_cancelled(lot_page):
    pg = lot_page
    set_poses(pg, (1.8, 8.0, 0), (15.85, 1.5, 90))
    pg.page.select_option("[data-testid=planner]", "BITstar")
    pg.set("time-limit", "30")
    pg.page.reload()
    pg.page.wait_for_function("() => wheelplan.mapShown()")
    assert pg.page.input_value("[data-testid=robot-model]") == "reeds-shepp"
    assert pg.page.input_value("[data-testid=param-turning_radius]") == "2.5"
    assert pg.page.input_value("[data-testid=fp-length]") == "3.6"
    assert pg.page.input_value("[data-testid=planner]") == "BITstar"
    assert pg.page.input_value("[data-testid=goal-x]") == "15.850"
    pg.page.click("[data-testid=plan-button]")
    pg.page.wait_for_function("() => document.querySelector('[data-testid=plan-status]').dataset.state === "
                              "'running' && wheelplan.planId()")
    pg.page.wait_for_timeout(500)
    pg.page.click("[data-testid=cancel-button]")
    pg.page.wait_for_function("() => document.querySelector('[data-testid=plan-status]').dataset.outcome",
                              timeout=30_000)
    assert pg.page.get_attribute("[data-testid=plan-status]", "data-outcome") == "cancelled"
    assert "Cancelled" in pg.page.text_content("[data-testid=plan-status]")
    pg.check_clean()


def test_a_page_on_another_origin_changes_nothing_and_a_map_name_is_shown_as_text(service, browser):
    """The probe's attacks from a real browser: a page served from another local port sends a map upload and a plan
    as a form would (a no-cors fetch, no preflight); the service stores neither.  A map whose name is markup is
    listed as that text, and its markup never runs."""
    import http.server
    import threading

    attacker = b"""<!DOCTYPE html><html><body><script>
    (async () => {
      const target = "%s";
      const form = new FormData();
      form.append("file", new Blob(["type octile\\nheight 1\\nwidth 1\\nmap\\n.\\n"]), "evil.map");
      await fetch(target + "/v1/maps", {method: "POST", mode: "no-cors", body: form}).catch(() => null);
      await fetch(target + "/v1/maps", {method: "POST", mode: "no-cors", headers: {"Content-Type": "text/plain"},
        body: JSON.stringify({name: "evil", info: {resolution: 1, width: 1, height: 1}, data: [0]})}).catch(() => null);
      await fetch(target + "/v1/plans", {method: "POST", mode: "no-cors", headers: {"Content-Type": "text/plain"},
        body: "{}"}).catch(() => null);
      document.title = "sent";
    })();
    </script></body></html>""" % service.url.encode()

    class Attacker(http.server.BaseHTTPRequestHandler):
        def do_GET(self):
            self.send_response(200)
            self.send_header("Content-Type", "text/html")
            self.end_headers()
            self.wfile.write(attacker)

        def log_message(self, *args):
            pass

    site = http.server.HTTPServer(("127.0.0.1", 0), Attacker)
    threading.Thread(target=site.serve_forever, daemon=True).start()
    with httpx.Client(base_url=service.url) as c:
        names = {m["name"] for m in c.get("/v1/maps").json()["maps"]}
        plans = c.get("/v1/plans").json()["total"]
    ctx = browser.new_context()
    try:
        page = ctx.new_page()
        page.goto(f"http://127.0.0.1:{site.server_address[1]}/")
        page.wait_for_function("() => document.title === 'sent'", timeout=30_000)
    finally:
        ctx.close()
        site.shutdown()
    with httpx.Client(base_url=service.url) as c:
        assert {m["name"] for m in c.get("/v1/maps").json()["maps"]} == names
        assert c.get("/v1/plans").json()["total"] == plans
        markup = '<img src=x onerror="window.pwned = 1">'
        r = c.post("/v1/maps", json={"name": markup, "info": {"resolution": 0.5, "width": 4, "height": 3},
                                     "data": [0] * 12})
        assert r.status_code == 201, r.text
        mid = r.json()["id"]
    pg = Page(browser, service.url)
    try:
        pg.page.goto(service.url + "/")
        pg.page.wait_for_selector("[data-testid=map-list] li")
        item = pg.page.locator("[data-testid=map-list] li", has_text="onerror")
        assert markup in item.first.inner_text()
        assert pg.page.evaluate("() => window.pwned === undefined")
        assert pg.page.locator("[data-testid=map-list] img").count() == 0
        pg.check_clean()
    finally:
        pg.close()
        with httpx.Client(base_url=service.url) as c:
            c.delete(f"/v1/maps/{mid}")
