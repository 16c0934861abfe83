"""The viewer page driven in a real headless Chromium (Selenium through Debian's chromedriver).

The service runs in a thread on a free local port; the browser loads
``/viewer?scene=ID``, draws the scene with WebGL (SwiftShader, no GPU), plans
from the page's controls and shows the service's errors. ``.ci/setup``
installs chromium, chromium-driver and the viewer's three.js; where they
cannot be installed these tests are skipped, saying what is missing.
"""

from __future__ import annotations

import io
import json
import shutil
import socket
import threading
import time
import urllib.error
import urllib.request
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from PIL import Image
from scenes import pillars_spec, translate
from service_helpers import SLOT_QUERY, make_settings, slot_spec

from service.app import create_app
from service.routes.viewer import assets_missing

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
CHROMEDRIVER = shutil.which("chromedriver")
BACKGROUND = (255, 255, 255)
PATH_RGB = (0xD6, 0x27, 0x28)

if CHROMIUM is None or CHROMEDRIVER is None:
    pytest.skip(
        "no headless browser: run `sudo apt-get install chromium chromium-driver` (.ci/setup does as root)",
        allow_module_level=True,
    )
if assets_missing():
    pytest.skip(
        "the viewer's three.js is not installed: run `npm ci --prefix service/viewer` (.ci/setup does)",
        allow_module_level=True,
    )

webdriver = pytest.importorskip("selenium.webdriver", reason="selenium is in the test extra: pip install -e '.[test]'")
from selenium.webdriver.chrome.service import Service  # noqa: E402
from selenium.webdriver.common.by import By  # noqa: E402
from selenium.webdriver.remote.webdriver import WebDriver  # noqa: E402
from selenium.webdriver.support.ui import Select, WebDriverWait  # noqa: E402

pytestmark = pytest.mark.slow


class LiveService:
    """The service on ``http://127.0.0.1:port`` in a background thread, with a tiny JSON client."""

    def __init__(self, tmp_path: Path, **settings: Any) -> None:
        import uvicorn

        with socket.socket() as probe:
            probe.bind(("127.0.0.1", 0))
            self.port = probe.getsockname()[1]
        self.base = f"http://127.0.0.1:{self.port}"
        self.headers = {"Content-Type": "application/json"}
        if "api_key" in settings:
            self.headers["X-API-Key"] = settings["api_key"]
        config = uvicorn.Config(
            create_app(make_settings(tmp_path, **settings)), host="127.0.0.1", port=self.port, log_level="warning"
        )
        self.server = uvicorn.Server(config)
        self.thread = threading.Thread(target=self.server.run, daemon=True)
        self.thread.start()
        deadline = time.monotonic() + 60
        while not self.server.started:
            if time.monotonic() > deadline or not self.thread.is_alive():
                raise RuntimeError("the service did not start")
            time.sleep(0.05)

    def call(self, method: str, path: str, body: Any = None) -> tuple[int, Any]:
        data = None if body is None else json.dumps(body).encode()
        request = urllib.request.Request(self.base + path, data=data, method=method, headers=self.headers)
        try:
            with urllib.request.urlopen(request, timeout=60) as response:
                return response.status, json.loads(response.read())
        except urllib.error.HTTPError as error:
            return error.code, json.loads(error.read())

    def stop(self) -> None:
        self.server.should_exit = True
        self.thread.join(timeout=10)


@pytest.fixture(scope="module")
def live(tmp_path_factory: pytest.TempPathFactory) -> Iterator[LiveService]:
    service = LiveService(tmp_path_factory.mktemp("live"))
    yield service
    service.stop()


@pytest.fixture(scope="module")
def browser(tmp_path_factory: pytest.TempPathFactory) -> Iterator[WebDriver]:
    options = webdriver.ChromeOptions()
    options.binary_location = str(CHROMIUM)
    for flag in (
        "--headless=new",
        "--no-sandbox",
        "--disable-gpu",
        # WebGL on the CPU: no GPU here, and Chromium no longer falls back to SwiftShader by itself
        "--use-angle=swiftshader",
        "--enable-unsafe-swiftshader",
        # the machine's network is closed: no background connections
        "--disable-background-networking",
        "--disable-component-update",
        "--disable-sync",
        "--no-first-run",
        "--disable-quic",
        "--window-size=1400,900",
        f"--user-data-dir={tmp_path_factory.mktemp('chromium')}",
    ):
        options.add_argument(flag)
    driver = webdriver.Chrome(options=options, service=Service(str(CHROMEDRIVER)))
    driver.set_page_load_timeout(60)
    yield driver
    driver.quit()


@pytest.fixture
def scene_id(live: LiveService) -> str:
    status, body = live.call("POST", "/scenes", slot_spec())
    assert status == 201, body
    return str(body["id"])


def _wait(browser: WebDriver, condition: Any, seconds: float = 60) -> Any:
    return WebDriverWait(browser, seconds, poll_frequency=0.1).until(condition)


def _open(browser: WebDriver, live: LiveService, scene_id: str) -> None:
    browser.get(f"{live.base}/viewer?scene={scene_id}")
    _wait(browser, lambda b: b.find_element(By.TAG_NAME, "body").get_attribute("data-ready") == "true")
    message = browser.find_element(By.ID, "message")
    assert "error" not in (message.get_attribute("class") or ""), message.text


def _canvas_pixels(browser: WebDriver) -> np.ndarray:
    canvas = browser.find_element(By.CSS_SELECTOR, "#view3d canvas")
    return np.asarray(Image.open(io.BytesIO(canvas.screenshot_as_png)).convert("RGB")).astype(int)


def _type(browser: WebDriver, element_id: str, text: str) -> None:
    field = browser.find_element(By.ID, element_id)
    field.clear()
    field.send_keys(text)


def _plan_from_page(browser: WebDriver, start: list[float], goal: list[float]) -> None:
    before = browser.find_element(By.ID, "result-plan").get_attribute("data-id")
    _type(browser, "start", " ".join(map(str, start)))
    _type(browser, "goal", " ".join(map(str, goal)))
    browser.find_element(By.ID, "plan-button").click()
    _wait(
        browser,
        lambda b: (
            b.find_element(By.ID, "plan-button").is_enabled()
            and (
                b.find_element(By.ID, "result-plan").get_attribute("data-id") not in ("", before)
                or "error" in (b.find_element(By.ID, "message").get_attribute("class") or "")
            )
        ),
    )


def test_the_scene_is_drawn_in_3d(browser: WebDriver, live: LiveService, scene_id: str) -> None:
    _open(browser, live, scene_id)
    pixels = _canvas_pixels(browser)
    drawn = np.any(pixels != BACKGROUND, axis=-1)
    assert drawn.mean() > 0.05, f"only {drawn.mean():.1%} of the canvas differs from the background"
    # the two walls are drawn in their own palette colours (blue #4e79a7 and orange #f28e2b, shaded)
    bluish = (pixels[..., 2] > pixels[..., 0] + 30) & (pixels[..., 2] < 235)
    orangish = (pixels[..., 0] > pixels[..., 2] + 60) & (pixels[..., 1] > pixels[..., 2] + 20)
    assert bluish.sum() > 500 and orangish.sum() > 500, (bluish.sum(), orangish.sum())
    legend = browser.find_element(By.ID, "legend").text
    assert "left — λ 1" in legend and "right — λ 1" in legend
    assert "bounds — walls: the whole ball stays inside them" in legend
    assert "bounds walls" in browser.find_element(By.ID, "scene-info").text


def test_a_centre_mode_scene_is_drawn_dashed_and_plans_from_its_faces(browser: WebDriver, live: LiveService) -> None:
    """bounds_mode centre: shown in the legend and the scene line, the box dashed, sites on its faces planned."""
    status, body = live.call("POST", "/scenes", slot_spec(bounds_mode="centre"))
    assert status == 201, body
    _open(browser, live, body["id"])
    assert (
        "bounds — centre: they confine the robot's centre only (dashed)" in browser.find_element(By.ID, "legend").text
    )
    assert "bounds centre" in browser.find_element(By.ID, "scene-info").text
    _plan_from_page(browser, [0.0, 1.0, 1.0], [10.0, 3.0, 1.0])  # on the faces x = 0 and x = 10: refused with walls
    message = browser.find_element(By.ID, "message")
    assert "error" not in (message.get_attribute("class") or ""), message.text
    plan_id = browser.find_element(By.ID, "result-plan").get_attribute("data-id")
    status, plan = live.call("GET", f"/scenes/{body['id']}/plans/{plan_id}")
    assert status == 200 and plan["path"][0] == [0.0, 1.0, 1.0] and plan["path"][-1] == [10.0, 3.0, 1.0]


def test_plan_from_the_controls_shows_the_services_answer(browser: WebDriver, live: LiveService, scene_id: str) -> None:
    _open(browser, live, scene_id)
    _plan_from_page(browser, SLOT_QUERY["start"], SLOT_QUERY["goal"])
    plan_id = browser.find_element(By.ID, "result-plan").get_attribute("data-id")
    status, plan = live.call("GET", f"/scenes/{scene_id}/plans/{plan_id}")
    assert status == 200, plan
    assert browser.find_element(By.ID, "result-length").text == f"{plan['length']:.4f}"
    assert float(browser.find_element(By.ID, "result-length").get_attribute("data-value") or "nan") == plan["length"]
    assert browser.find_element(By.ID, "result-clearance").text == f"{plan['min_clearance']:.4f}"

    # the path is drawn in its colour; the translucent zone and slice plane tint it until they are hidden
    def path_pixels() -> int:
        return int(np.all(np.abs(_canvas_pixels(browser) - PATH_RGB) <= 12, axis=-1).sum())

    tinted = path_pixels()
    browser.find_element(By.ID, "show-zone").click()
    browser.find_element(By.ID, "show-plane").click()
    assert path_pixels() > max(50, tinted)
    # the slice panel marks where the path crosses the middle x layer
    Select(browser.find_element(By.ID, "slice-axis")).select_by_visible_text("x")
    _wait(browser, lambda b: "at x = " in b.find_element(By.ID, "slice-info").text)
    info = browser.find_element(By.ID, "slice-info")
    assert info.get_attribute("data-crossings") == "1", info.text
    assert browser.execute_script("return document.getElementById('slice-image').naturalWidth") > 0
    # the ring sits where the path crosses the layer: picture column u (y here) to the right, v (z) upwards;
    # a low corner-to-corner path and a layer near the start, so a flipped axis would put it elsewhere
    _plan_from_page(browser, [1.0, 0.6, 0.4], [9.0, 3.4, 0.4])
    _, plan = live.call(
        "GET", f"/scenes/{scene_id}/plans/{browser.find_element(By.ID, 'result-plan').get_attribute('data-id')}"
    )
    browser.execute_script(
        "const s = document.getElementById('slice-index'); s.value = '6'; s.dispatchEvent(new Event('change'))"
    )
    _wait(browser, lambda b: "(index 6)" in b.find_element(By.ID, "slice-info").text)
    _, geometry = live.call("GET", f"/scenes/{scene_id}/geometry")
    grid = geometry["grid"]
    index = int(browser.find_element(By.ID, "slice-index").get_attribute("value") or "-1")
    x = grid["origin"][0] + index * grid["pitch"]
    path = np.asarray(plan["path"])
    k = int(np.flatnonzero((path[:-1, 0] - x) * (path[1:, 0] - x) <= 0)[0])
    crossing = path[k] + (x - path[k, 0]) / (path[k + 1, 0] - path[k, 0]) * (path[k + 1] - path[k])
    width, _ = browser.execute_script("const c = document.getElementById('slice-overlay'); return [c.width, c.height]")
    scale = width // grid["shape"][1]
    column = ((crossing[1] - grid["origin"][1]) / grid["pitch"] + 0.5) * scale
    row = (grid["shape"][2] - 0.5 - (crossing[2] - grid["origin"][2]) / grid["pitch"]) * scale
    radius = max(4, width / 40)
    alpha = "return document.getElementById('slice-overlay').getContext('2d').getImageData(arguments[0], arguments[1], 1, 1).data[3]"
    assert browser.execute_script(alpha, int(column + radius), int(row)) > 0  # on the ring
    assert browser.execute_script(alpha, int(column - radius), int(row)) > 0
    assert browser.execute_script(alpha, int(column), int(row)) == 0  # its centre is clear
    assert abs(crossing[1] - 2.0) > 0.5 and abs(crossing[2] - 1.0) > 0.3  # off both mid-lines of the layer


def test_a_reload_shows_the_newest_plan_with_its_request(browser: WebDriver, live: LiveService, scene_id: str) -> None:
    _open(browser, live, scene_id)
    _plan_from_page(browser, [1.0, 1.5, 0.5], SLOT_QUERY["goal"])
    plan_id = browser.find_element(By.ID, "result-plan").get_attribute("data-id")
    browser.refresh()
    _wait(browser, lambda b: b.find_element(By.TAG_NAME, "body").get_attribute("data-ready") == "true")
    assert browser.find_element(By.ID, "result-plan").get_attribute("data-id") == plan_id
    assert browser.find_element(By.ID, "start").get_attribute("value") == "1 1.5 0.5"
    assert (
        browser.find_element(By.ID, "goal").get_attribute("value") == "9 3 1"
    )  # SLOT_QUERY["goal"] as the page writes it


def test_a_blocked_start_shows_the_services_message(browser: WebDriver, live: LiveService, scene_id: str) -> None:
    _open(browser, live, scene_id)
    inside = [5.0, 0.75, 1.0]  # in the left wall
    _plan_from_page(browser, inside, SLOT_QUERY["goal"])
    message = browser.find_element(By.ID, "message")
    assert "error" in (message.get_attribute("class") or "")
    status, problem = live.call(
        "POST",
        f"/scenes/{scene_id}/plans",
        {"start": inside, "goal": SLOT_QUERY["goal"], "radius": 0.0, "mode": "zone"},
    )
    assert status == 422 and problem["kind"] == "point_blocked", problem
    assert message.text == f"{problem['title']}: {problem['detail']}"
    assert browser.find_element(By.ID, "result-length").text == "–"


def test_refresh_after_a_move_shows_the_new_version(browser: WebDriver, live: LiveService, scene_id: str) -> None:
    _open(browser, live, scene_id)
    _plan_from_page(browser, SLOT_QUERY["start"], SLOT_QUERY["goal"])
    first = browser.find_element(By.ID, "result-plan").get_attribute("data-id")
    status, moved = live.call("PATCH", f"/scenes/{scene_id}/obstacles/left", {"transform": translate(5, 0.5, 1)})
    assert status == 200 and moved["version"] == 2, moved
    browser.find_element(By.ID, "refresh-button").click()
    _wait(
        browser,
        lambda b: (
            "version 2" in b.find_element(By.ID, "scene-info").text
            and b.find_element(By.ID, "result-plan").get_attribute("data-id") not in ("", first)
        ),
    )
    plan_id = browser.find_element(By.ID, "result-plan").get_attribute("data-id")
    status, plan = live.call("GET", f"/scenes/{scene_id}/plans/{plan_id}")
    assert status == 200 and plan["version"] == 2, plan
    assert browser.find_element(By.ID, "result-length").text == f"{plan['length']:.4f}"
    assert "(version 2)" in browser.find_element(By.ID, "result-plan").text


def test_a_keyed_service_asks_for_the_key_and_then_draws(browser: WebDriver, tmp_path: Path) -> None:
    keyed = LiveService(tmp_path, api_key="sesame")
    try:
        status, scene = keyed.call("POST", "/scenes", slot_spec())
        assert status == 201, scene
        browser.get(f"{keyed.base}/viewer?scene={scene['id']}")
        browser.execute_script(
            "localStorage.clear(); sessionStorage.clear()"
        )  # no key from an earlier page on this origin
        browser.refresh()
        _wait(browser, lambda b: b.find_element(By.TAG_NAME, "body").get_attribute("data-ready") == "true")
        message = browser.find_element(By.ID, "message")
        assert "error" in (message.get_attribute("class") or "")
        assert "API key missing or wrong" in message.text and "enter the API key above" in message.text
        _type(browser, "api-key", "sesame\n")  # change event: stored, then the scenes and the scene load
        _wait(browser, lambda b: "version 1" in b.find_element(By.ID, "scene-info").text)
        assert "error" not in (browser.find_element(By.ID, "message").get_attribute("class") or "")
        options = [o.text for o in browser.find_elements(By.CSS_SELECTOR, "#scene-select option")]
        assert options == ["(choose a scene)", "slot (ready)"]
        # unticked "remember": the key lives in this tab's sessionStorage only, never in localStorage
        stored = browser.execute_script(
            'return [sessionStorage.getItem("rfvol-api-key"), localStorage.getItem("rfvol-api-key")]'
        )
        assert stored == ["sesame", None]
        browser.find_element(By.ID, "remember-key").click()  # ticked: kept across sessions instead
        stored = browser.execute_script(
            'return [sessionStorage.getItem("rfvol-api-key"), localStorage.getItem("rfvol-api-key")]'
        )
        assert stored == [None, "sesame"]
        browser.find_element(By.ID, "remember-key").click()
        stored = browser.execute_script(
            'return [sessionStorage.getItem("rfvol-api-key"), localStorage.getItem("rfvol-api-key")]'
        )
        assert stored == ["sesame", None]
    finally:
        keyed.stop()


def test_alternatives_are_listed_drawn_and_picked(browser: WebDriver, live: LiveService) -> None:
    """Three pillars: three alternatives listed shortest first, the others drawn thin in their colour, a click shows one."""
    status, body = live.call("POST", "/scenes", pillars_spec())
    assert status == 201, body
    _open(browser, live, body["id"])
    _type(browser, "alternatives", "3")
    _plan_from_page(browser, [0.5, 0.5, 1.5], [7.5, 5.5, 1.5])
    items = browser.find_elements(By.CSS_SELECTOR, "#alternatives-list li")
    _, plan = live.call(
        "GET", f"/scenes/{body['id']}/plans/{browser.find_element(By.ID, 'result-plan').get_attribute('data-id')}"
    )
    assert len(items) == len(plan["alternatives"]) == 3
    assert [float(i.get_attribute("data-length") or "nan") for i in items] == [
        a["length"] for a in plan["alternatives"]
    ]
    assert items[0].get_attribute("class") == "picked"
    browser.find_element(By.ID, "show-zone").click()
    browser.find_element(By.ID, "show-plane").click()
    purple = np.all(np.abs(_canvas_pixels(browser) - np.array([0x8E, 0x6B, 0xBF])) <= 12, axis=-1).sum()
    assert purple > 50, purple
    items[1].click()
    second = plan["alternatives"][1]
    assert browser.find_element(By.ID, "result-length").text == f"{second['length']:.4f}"
    assert browser.find_elements(By.CSS_SELECTOR, "#alternatives-list li")[1].get_attribute("class") == "picked"
