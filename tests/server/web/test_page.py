"""The browser operator page in headless Chromium against a real server and simulator.

Desktop: it loads, connects, renders the robot from the URDF meshes (screenshots with the robot
shown and hidden must differ substantially), its forward kinematics agree with the server's end
effector, and a held key moves the end effector in the server's state stream.
Copilot: the hand policy's badge shows whose the hand is, its phase and grip force, and when a
release lets go.
WebXR: through an injected XR input layer (`fake_xr.js`; no headset here) the page streams
controller poses (grip = clutch, trigger = hand closure, A = grasp request) and hand-tracking
joints, mapped exactly like `protocol.hand_layouts.wrist_frame_hand`, with a left pinch as clutch.
"""

from __future__ import annotations

import io
import time
from collections.abc import Iterator
from pathlib import Path

import httpx
import numpy as np
import pytest
from PIL import Image, ImageChops
from scipy.spatial.transform import Rotation

from clients.vr_bridge.recording import parse_recording
from protocol.hand_layouts import LAYOUTS, WEBXR_JOINT_IDS, wrist_frame_hand
from sim.teleop.synthetic_hand import synthetic_hand
from tests.server.live_server import LiveServer, create_session, end_session
from tests.server.web.browser import browser  # noqa: F401  (fixture)

FAKE_XR = Path(__file__).with_name("fake_xr.js")
READY_TIMEOUT_MS = 120_000
MOVE_TIMEOUT_MS = 30_000


@pytest.fixture(scope="module")
def session(live_server: LiveServer) -> Iterator[dict]:
    created = create_session(live_server)
    yield created
    end_session(live_server, created["id"])


def _open(browser, live_server: LiveServer, session: dict, *, fake_xr: bool = False):  # noqa: F811
    page = browser.new_page(viewport={"width": 960, "height": 640})
    errors: list[str] = []
    page.on("pageerror", lambda error: errors.append(str(error)))
    if fake_xr:
        page.add_init_script(path=str(FAKE_XR))
    # The token and the key in the fragment: never sent to the server (docs/security.md).
    page.goto(f"{live_server.base_url}/web/?session={session['id']}&operator=webtest"
              f"#token={session['operator_token']}&key={live_server.api_key}")
    page.wait_for_function("window.tandem && (window.tandem.error || (window.tandem.ready "
                           "&& window.tandem.session.state !== null))", timeout=READY_TIMEOUT_MS)
    assert page.evaluate("window.tandem.error") is None, page.evaluate("window.tandem.error")
    # Each test starts from a fresh episode: the robot back at its rest pose. Reset once the
    # page holds the seat: the module's session is shared, and when the server notices an
    # earlier test's page leave only after a reset, the fresh episode is the one that page
    # left, and its grace period abandons it (``operator_lost``) while this page loads.
    reset = httpx.post(f"{live_server.base_url}/api/v1/sessions/{session['id']}/reset",
                       json={}, headers=live_server.auth_headers, timeout=120,
                       trust_env=False)
    reset.raise_for_status()
    page.wait_for_function(f"window.tandem.session.state.episode === {reset.json()['episode']}",
                           timeout=READY_TIMEOUT_MS)
    return page, errors


def _wait_until(page, expression: str, timeout_s: float, context=None) -> None:
    """Evaluate `expression` in the page every 0.1 s until it is true; fail after `timeout_s`,
    saying what `context()` returns then (the session's episodes, the page's events...)."""
    deadline = time.monotonic() + timeout_s
    while not page.evaluate(expression):
        if time.monotonic() > deadline:
            seen = "" if context is None else f"; {context()}"
            raise AssertionError(f"not true after {timeout_s:g} s: {expression}{seen}")
        time.sleep(0.1)


def _canvas_png(page) -> Image.Image:
    count = page.evaluate("window.tandem.view.renderCount")
    page.evaluate("window.tandem.view.dirty = true")
    page.wait_for_function(f"window.tandem.view.renderCount > {count}")
    return Image.open(io.BytesIO(page.locator("#view").screenshot())).convert("RGB")


def _ee(page) -> list[float]:
    return page.evaluate("window.tandem.session.state.ee_pose.p")


@pytest.mark.slow
def test_page_connects_renders_the_robot_and_keys_move_it(browser, live_server, session  # noqa: F811
                                                          ) -> None:
    # A calibration saved earlier for this operator's browser keyboard is found and used.
    saved = httpx.put(f"{live_server.base_url}/api/v1/calibrations", trust_env=False,
                      headers=live_server.auth_headers, json={
        "operator": "webtest", "device_kind": "keyboard", "device_model": "browser",
        "rotation": [1, 0, 0, 0, 1, 0, 0, 0, 1], "scale": 1.5, "offsets": {}})
    assert saved.status_code == 200, saved.text
    page, errors = _open(browser, live_server, session)
    try:
        page.wait_for_function("window.tandem.calibration.scale === 1.5")
        assert "saved calibration" in page.locator("#calibration-status").inner_text()
        assert page.evaluate("window.tandem.view.robot.meshesLoaded") >= 10
        assert not page.locator("#hand-status").is_visible()  # teleop: the operator's hand
        with_robot = _canvas_png(page)
        page.evaluate("window.tandem.view.robot.root.visible = false")
        without_robot = _canvas_png(page)
        page.evaluate("window.tandem.view.robot.root.visible = true")
        difference = np.asarray(ImageChops.difference(with_robot, without_robot)).max(axis=2)
        robot_share = float((difference > 24).mean())
        assert robot_share > 0.02, f"the robot covers only {robot_share:.1%} of the view"
        assert np.asarray(with_robot).std() > 10  # not a blank canvas

        before = _ee(page)
        page.keyboard.down("KeyW")  # held: +x of the robot base at the page's max speed
        try:
            page.wait_for_function(f"window.tandem.session.state.ee_pose.p[0] > {before[0] + 0.05}",
                                   timeout=MOVE_TIMEOUT_MS)
        finally:
            page.keyboard.up("KeyW")
        after = _ee(page)
        assert abs(after[1] - before[1]) < 0.03 and abs(after[2] - before[2]) < 0.03
        assert page.evaluate("window.tandem.device.kind") == "keyboard"
        # Shift + drag on the view moves the end effector in the horizontal plane.
        box = page.locator("#view").bounding_box()
        x, y = box["x"] + box["width"] / 2, box["y"] + box["height"] / 2
        start = _ee(page)
        page.keyboard.down("Shift")
        page.mouse.move(x, y)
        page.mouse.down()
        page.mouse.move(x, y - 100, steps=20)  # 15 cm at 1.5 mm/px
        page.mouse.up()
        page.keyboard.up("Shift")
        page.wait_for_function(
            f"Math.hypot(window.tandem.session.state.ee_pose.p[0] - {start[0]}, "
            f"window.tandem.session.state.ee_pose.p[1] - {start[1]}) > 0.02",
            timeout=MOVE_TIMEOUT_MS)
        assert page.locator("#control-source").inner_text() in ("human", "hold")
        assert page.locator("#latency").inner_text().endswith("ms)") or "ms" in \
            page.locator("#latency").inner_text()
        # The page's forward kinematics put the EE link where the server says the EE is.
        gap = page.evaluate("""() => {
            const t = window.tandem, state = t.session.state, robot = t.view.robot;
            robot.setQpos(state.qpos);
            t.view.base.updateMatrixWorld(true);
            const base = t.view.base.matrixWorld.clone().invert();
            const ee = robot.links.get(robot.model.ee_link).matrixWorld.clone().premultiply(base);
            const p = [ee.elements[12], ee.elements[13], ee.elements[14]];
            return Math.hypot(...p.map((c, i) => c - state.ee_pose.p[i]));
        }""")
        assert gap < 0.002, f"page FK is {gap * 1000:.1f} mm off the server's end effector"
        assert errors == []
    finally:
        page.close()


@pytest.mark.slow
def test_webxr_controller_drives_the_robot(browser, live_server, session) -> None:  # noqa: F811
    page, errors = _open(browser, live_server, session, fake_xr=True)
    try:
        page.evaluate("""window.__fakeXR.setSources([
            {kind: 'controller', handedness: 'right', pose: {p: [0.2, 1.0, -0.3], q: [1, 0, 0, 0]},
             profiles: ['oculus-touch-v3']},
            {kind: 'controller', handedness: 'left', pose: {p: [-0.2, 1.0, -0.3], q: [1, 0, 0, 0]}},
        ])""")
        page.click("#enter-xr")
        page.wait_for_function("window.tandem.xr && window.tandem.lastController !== null")
        before = _ee(page)
        page.evaluate("window.__fakeXR.press('right', 1, true)")   # squeeze: clutch
        page.evaluate("window.__fakeXR.press('right', 0, false, 0.6)")  # trigger 60 %
        page.wait_for_function("window.tandem.lastController.grip === 1")
        page.evaluate("window.__fakeXR.glide('right', [0, 0, -0.12], 1.0)")  # 12 cm forward
        page.wait_for_function(f"window.tandem.session.state.ee_pose.p[0] > {before[0] + 0.05}",
                               timeout=MOVE_TIMEOUT_MS)
        sent = page.evaluate("window.tandem.lastController")
        assert sent["trigger"] == pytest.approx(0.6) and "squeeze" in sent["buttons"]
        # Inside the headset the DOM status bar is not visible: the in-scene panel says it.
        page.wait_for_function("window.tandem.view.hud.userData.text.length === 2")
        assert page.evaluate("window.tandem.view.hud.userData.text[0]").startswith(
            ("human", "hold"))
        assert page.evaluate("window.tandem.device") ["kind"] == "controller"
        page.evaluate("window.__fakeXR.press('right', 4, true)")  # A: request grasp
        page.wait_for_function("window.tandem.sentIntents.some(i => i.intent === 'request_grasp')")
        seq = page.evaluate(
            "window.tandem.sentIntents.find(i => i.intent === 'request_grasp').seq")
        # Teleop mode has no grasp policy: the server says so, about exactly that message.
        page.wait_for_function(f"window.tandem.session.errors.some(e => e.ref_seq === {seq})",
                               timeout=MOVE_TIMEOUT_MS)
        assert errors == []
    finally:
        page.close()


def _webxr_hand(rng: np.random.Generator, closure: float) -> np.ndarray:
    """(25, 4, 4) WebXR joint poses of a synthetic right hand somewhere in front of the user."""
    wrist = np.eye(4)
    wrist[:3, :3] = Rotation.from_rotvec(rng.normal(scale=0.6, size=3)).as_matrix()
    wrist[:3, 3] = [0.15, 1.05, -0.35]
    joints = np.tile(np.eye(4), (25, 1, 1))
    for k, j in enumerate(LAYOUTS["webxr"].indices):
        joints[j, :3, 3] = wrist[:3, :3] @ synthetic_hand(closure)[k] + wrist[:3, 3]
    for metacarpal, knuckle in ((5, 6), (10, 11), (15, 16), (20, 21)):
        joints[metacarpal, :3, 3] = 0.5 * (wrist[:3, 3] + joints[knuckle, :3, 3])
    joints[0] = wrist
    return joints


def _column_major(joints: np.ndarray) -> list[list[float]]:
    return [pose.T.reshape(-1).astype(np.float32).astype(float).tolist() for pose in joints]


@pytest.mark.slow
def test_webxr_hand_tracking_maps_joints_like_the_protocol(browser, live_server, session  # noqa: F811
                                                           ) -> None:
    rng = np.random.default_rng(8)
    right = _webxr_hand(rng, 0.2)
    left_open = _webxr_hand(rng, 0.0)
    left_pinched = left_open.copy()
    thumb, index = WEBXR_JOINT_IDS.index("thumb-tip"), WEBXR_JOINT_IDS.index("index-finger-tip")
    left_pinched[thumb, :3, 3] = left_pinched[index, :3, 3] + [0.005, 0.0, 0.0]
    page, errors = _open(browser, live_server, session, fake_xr=True)
    try:
        page.evaluate("""([ids, right, left]) => window.__fakeXR.setSources([
            {kind: 'hand', handedness: 'right', jointIds: ids, joints: right},
            {kind: 'hand', handedness: 'left', jointIds: ids, joints: left},
        ])""", [list(WEBXR_JOINT_IDS), _column_major(right), _column_major(left_open)])
        page.evaluate("window.tandem.recorder.start({kind: 'vr_hand', frame: 'y_up', "
                      "model: 'fake-hand'})")
        page.click("#enter-xr")
        page.wait_for_function("window.tandem.lastHand !== null")
        sent = page.evaluate("window.tandem.lastHand")
        # The same joints (as float32, as WebXR delivers them) through the Python mapping.
        as_sent = np.array([np.array(m).reshape(4, 4).T for m in _column_major(right)])
        wrist, keypoints = wrist_frame_hand(as_sent, "webxr")
        np.testing.assert_allclose(sent["keypoints"], keypoints, atol=2e-5)
        np.testing.assert_allclose(sent["wrist"]["p"], wrist[:3, 3], atol=1e-6)
        q = sent["wrist"]["q"]
        np.testing.assert_allclose(Rotation.from_quat([q[1], q[2], q[3], q[0]]).as_matrix(),
                                   wrist[:3, :3], atol=1e-5)
        assert page.evaluate("window.tandem.device.kind") == "vr_hand"
        assert not page.evaluate(
            "window.tandem.sentIntents.some(i => i.intent === 'clutch_engage')")
        page.evaluate("(left) => window.__fakeXR.setJoints('left', left)",
                      _column_major(left_pinched))
        page.wait_for_function("window.tandem.sentIntents.some(i => i.intent === 'clutch_engage')")
        # The server latched the clutch and engages it on the next fresh hand sample.
        page.wait_for_function("window.tandem.session.state.clutch === true",
                               timeout=MOVE_TIMEOUT_MS)
        # What the page recorded is a valid bridge recording (replayable by tandem-vr-bridge).
        # Hand samples go out once per XR frame, and the clutch can latch after only a few
        # frames on a busy machine (3 once in CI): wait for a few more before reading.
        page.wait_for_function("window.tandem.recorder.lines.filter("
                               "l => JSON.parse(l).type === 'hand').length > 3",
                               timeout=MOVE_TIMEOUT_MS)
        recording = parse_recording(page.evaluate("window.tandem.recorder.toJSONL()").splitlines())
        kinds = [m.type for m in recording.messages]
        assert recording.header.frame == "y_up" and kinds.count("hand") > 3
        assert any(getattr(m, "intent", None) == "clutch_engage" for m in recording.messages)
        assert errors == []
    finally:
        page.close()


@pytest.fixture(scope="module")
def copilot_session(live_server: LiveServer) -> Iterator[dict]:
    created = create_session(live_server, mode="copilot")
    yield created
    end_session(live_server, created["id"])


@pytest.mark.slow
def test_copilot_page_shows_the_hand_policy(browser, live_server, copilot_session  # noqa: F811
                                            ) -> None:
    page, errors = _open(browser, live_server, copilot_session)
    try:
        badge = page.locator("#hand-status")
        page.wait_for_function("!document.getElementById('hand-status').hidden",
                               timeout=MOVE_TIMEOUT_MS)
        assert badge.is_visible() and badge.bounding_box()["width"] > 50
        # Open, waiting for the object: a release would do nothing yet.
        text = badge.inner_text()
        assert text.startswith("Hand: policy — open — ") and text.endswith(
            " N; closes at the object"), text
        assert badge.get_attribute("data-releasable") == "false"
        # "Grasp" (the page's keyboard or the A button send the same intent): the policy
        # closes, and the badge says a release would now open it.
        page.evaluate("window.tandem.session.send({type: 'intent', intent: 'request_grasp', "
                      "source: 'button'})")
        page.wait_for_function("document.getElementById('hand-status').dataset.releasable "
                               "=== 'true'", timeout=MOVE_TIMEOUT_MS)
        text = badge.inner_text()
        assert text.split(" — ")[1] in ("closing", "holding"), text
        assert text.endswith("; release to open"), text
        force = float(text.split(" — ")[2].split(" N")[0])
        assert force >= 0.0
        assert page.locator("#control-source").inner_text() in ("human", "hold")
        assert errors == []
    finally:
        page.close()


@pytest.mark.slow
def test_the_rewind_button_goes_back_and_shows_a_refusal(browser, live_server, session  # noqa: F811
                                                         ) -> None:
    page, errors = _open(browser, live_server, session)
    try:
        # This wait timed out in whole-module runs, never alone: the fresh episode had been
        # abandoned (`operator_lost`) by the grace period an earlier test's page left on the
        # module's session. The grace now abandons only the episode its operator left, and
        # `_open` resets once its page holds the seat; a failure says what it saw.
        def seen() -> str:
            detail = httpx.get(f"{live_server.base_url}/api/v1/sessions/{session['id']}",
                               headers=live_server.auth_headers, timeout=30,
                               trust_env=False).json()
            return (f"step {page.evaluate('window.tandem.session.state.step')}, episodes "
                    f"{[(e['index'], e['status'], e['reason']) for e in detail['episodes']][-3:]}"
                    f", page events {page.evaluate('window.tandem.events')[-5:]}")

        _wait_until(page, "window.tandem.session.state.step >= 30", MOVE_TIMEOUT_MS / 1000,
                    seen)
        episode = page.evaluate("window.tandem.session.state.episode")
        page.fill("#rewind-seconds", "1")
        page.click("#rewind")
        # A new episode, linked to the one the button rewound (1 s = 20 steps back).
        page.wait_for_function(f"window.tandem.session.state.episode === {episode + 1}",
                               timeout=MOVE_TIMEOUT_MS)
        started = f'"rewound_from":{{"episode":{episode},'
        page.wait_for_function(f"window.tandem.events.some((e) => e.startsWith('episode_start') "
                               f"&& e.includes('{started}'))", timeout=MOVE_TIMEOUT_MS)
        assert any(e.startswith("episode_end") and '"outcome":"rewound"' in e
                   for e in page.evaluate("window.tandem.events"))
        page.fill("#rewind-seconds", "500")  # beyond what the session holds: refused, shown
        page.click("#rewind")
        page.wait_for_function("window.tandem.events.some((e) => "
                               "e.startsWith('error rewind_refused'))", timeout=MOVE_TIMEOUT_MS)
        refusal = next(e for e in page.evaluate("window.tandem.events")
                       if e.startswith("error rewind_refused"))
        assert "valid range" in refusal and f"of episode {episode + 1}" in refusal
        assert page.evaluate("window.tandem.sentRewinds.map((r) => r.seconds)") == [1, 500]
        assert errors == []
    finally:
        page.close()
