"""The participant page against the real app (`meshstudy serve` of the demo study on SQLite) in headless
Chromium: complete runs by mouse and by keyboard, both meshes drawn, one camera, reload, offline, checks."""

from __future__ import annotations

import json
from typing import Any

import numpy as np
import pytest
from playwright.sync_api import BrowserContext, Page

from tests.web.conftest import LiveServer
from tests.web.driver import (
    answer_questionnaire,
    consent,
    current_trial,
    halves,
    lit_fraction,
    rate_current,
    run_with_mouse,
    screen,
    screenshot_array,
    session,
    wait_rendered,
    wait_screen,
)

pytestmark = pytest.mark.browser

INTERACTION_KEYS = {"time_on_trial_ms", "time_to_first_interaction_ms", "rotations", "rotation_extent_deg", "zooms",
                    "zoom_extent", "camera_samples", "focus_losses", "window"}


def session_after_consent(page: Page) -> dict[str, Any]:
    page.wait_for_function("document.body.dataset.sessionId")
    return session(page)


def assert_fits_window(page: Page) -> None:
    """Everything of the trial screen is inside the window, and the views get most of it."""
    vw, vh = page.viewport_size["width"], page.viewport_size["height"]  # type: ignore[index]
    for sel in ("#progress-label", "#stage", "#rating-options", "#next-button", "#rating-labels"):
        box = page.locator(sel).bounding_box()
        assert box is not None, sel
        assert box["x"] >= 0 and box["y"] >= 0 and box["x"] + box["width"] <= vw + 0.5, (sel, box)
        assert box["y"] + box["height"] <= vh + 0.5, (sel, box, vh)
    stage = page.locator("#stage").bounding_box()
    assert stage is not None and stage["height"] >= 0.6 * vh and stage["width"] == vw


def ratings_of(server: LiveServer, session_id: str) -> dict[int, tuple[int, dict[str, Any], str]]:
    rows = server.query("SELECT trial_id, score, interaction, client_id FROM rating WHERE session_id = ?", session_id)
    out = {}
    for trial_id, score, interaction, client_id in rows:
        assert trial_id not in out, f"trial {trial_id} rated twice"
        out[int(trial_id)] = (int(score), json.loads(interaction) if interaction else {}, client_id)
    return out


def same_image(a: np.ndarray, b: np.ndarray) -> bool:
    d = np.abs(a.astype(np.int16) - b.astype(np.int16)).max(axis=2)
    return int(d.max()) <= 3 and float((d > 0).mean()) < 1e-3


def drag(page: Page, x0: float, y0: float, dx: float, dy: float) -> None:
    box = page.locator("#stage").bounding_box()
    assert box is not None
    before = int(page.get_attribute("#stage", "data-frame") or 0)
    page.mouse.move(box["x"] + x0, box["y"] + y0)
    page.mouse.down()
    for i in range(1, 9):
        page.mouse.move(box["x"] + x0 + dx * i / 8, box["y"] + y0 + dy * i / 8)
    page.mouse.up()
    page.wait_for_function(f"Number(document.getElementById('stage').dataset.frame) > {before}")
    page.evaluate("new Promise(r => requestAnimationFrame(() => requestAnimationFrame(r)))")


def test_complete_run_by_mouse_stores_every_rating_with_its_interaction(page: Page, live_server: LiveServer) -> None:
    page.set_viewport_size({"width": 1280, "height": 1024})
    errors: list[str] = []
    page.on("pageerror", lambda e: errors.append(str(e)))
    page.on("console", lambda m: errors.append(m.text) if m.type == "error" else None)
    page.goto(f"{live_server.base}/s/demo?PROLIFIC_PID=pid-mouse&STUDY_ID=st&SESSION_ID=se")
    consent(page)
    checked: dict[str, Any] = {"drawn": False, "same_camera": False}

    def on_trial(page: Page, tid: int) -> None:
        trial = current_trial(page)
        assert trial is not None
        label = page.inner_text("#progress-label")
        if trial["kind"] == "trial":
            real = [t for t in session(page)["trials"] if t["kind"] == "trial"]
            assert label == f"Trial {real.index(trial) + 1} of {len(real)}"
        assert page.get_attribute("#stage", "data-geometries") == "2", "geometries of earlier pairs not disposed"
        urls = page.evaluate("[document.getElementById('stage').dataset.leftUrl, "
                             "document.getElementById('stage').dataset.rightUrl]")
        ref, stim = trial["reference_url"], trial["stimulus_url"]
        assert urls == ([ref, stim] if trial["reference_side"] == "left" else [stim, ref])
        if not checked["drawn"]:
            page.evaluate("window.dispatchEvent(new Event('blur'))")  # the participant looks at another window
            checked["blurred"] = tid
            left, right = halves(screenshot_array(page))
            assert lit_fraction(left) > 0.03 and lit_fraction(right) > 0.03, "both meshes must be drawn"
            ref_label = page.inner_text(f"#label-{trial['reference_side']}")
            assert ref_label == "Original"
            checked["drawn"] = True
            assert_fits_window(page)
        if trial["stimulus_url"] == trial["reference_url"] and not checked["same_camera"]:
            # a hidden-reference pair: the same mesh twice, so one camera means identical halves
            page.evaluate("document.querySelectorAll('.side-label').forEach(e => e.style.visibility = 'hidden')")
            l0, r0 = halves(screenshot_array(page, "canvas"))
            assert same_image(l0, r0)
            drag(page, 200, 300, 150, 70)
            l1, r1 = halves(screenshot_array(page, "canvas"))
            page.evaluate("document.querySelectorAll('.side-label').forEach(e => e.style.visibility = '')")
            assert np.abs(l1.astype(int) - l0).max() > 40, "the drag did not rotate the view"
            assert same_image(l1, r1), "a drag on the left view must change the right view identically"
            checked["same_camera"] = True

    given = run_with_mouse(page, on_trial=on_trial)
    blurred = checked.pop("blurred")
    assert checked == {"drawn": True, "same_camera": True}
    code = page.inner_text("#completion-code")
    assert code and code == page.evaluate("document.body.dataset.completionCode")
    href = page.get_attribute("#redirect-link", "href")
    assert href is not None and f"done={code}" in href and "pid=pid-mouse" in href

    sid = page.evaluate("document.body.dataset.sessionId")
    stored = ratings_of(live_server, sid)
    trials = live_server.query("SELECT id FROM trial WHERE session_id = ?", sid)
    assert len(stored) == len(trials) == len(given) > 5
    for tid, score in given.items():
        s, interaction, _ = stored[tid]
        assert s == score
        assert set(interaction) >= INTERACTION_KEYS
        assert interaction["time_on_trial_ms"] >= 1000 * 0.6
        assert interaction["window"] == {"width": 1280, "height": 1024}
        assert interaction["camera_samples"] and len(interaction["camera_samples"][0]) == 8
    assert [t for t, (_, i, _) in stored.items() if i["focus_losses"]] == [blurred]
    rotated = [i for _, i, _ in stored.values() if i["rotations"] > 0]
    assert len(rotated) == 1 and rotated[0]["rotation_extent_deg"] > 5
    status, done, answers = live_server.query(
        "SELECT s.status, s.questionnaire_done, "
        "(SELECT count(*) FROM questionnaire_answer q WHERE q.session_id = s.id) FROM session s WHERE s.id = ?", sid)[0]
    assert status == "complete" and done and answers >= 2
    assert not errors, errors


def test_keyboard_only_run_completes(page: Page, live_server: LiveServer) -> None:
    page.set_viewport_size({"width": 1366, "height": 768})
    page.goto(f"{live_server.base}/s/demo")
    wait_screen(page, "consent")
    kb = page.keyboard
    focused = "document.activeElement && document.activeElement.id"
    for _ in range(10):
        kb.press("Tab")
        if page.evaluate(focused) == "consent-check":
            break
    kb.press("Space")
    kb.press("Tab")
    assert page.evaluate(focused) == "consent-button"
    kb.press("Enter")
    given: list[int] = []
    shown_examples: list[int] = []
    keys = [["7"], ["1", "0"], ["0"], ["ArrowRight", "ArrowRight"], ["3"]]
    while True:
        name = wait_screen(page, "instructions", "interlude", "view", "questionnaire", "finish")
        if name in ("instructions", "interlude"):
            for _ in range(10):
                kb.press("Tab")
                if page.evaluate(focused) == f"{name}-button":
                    break
            kb.press("Enter")
            page.wait_for_function(f"document.body.dataset.screen !== '{name}'")
        elif name == "view":
            wait_rendered(page)
            training = page.evaluate("!document.getElementById('training-caption').hidden")
            marker = page.evaluate("document.getElementById('stage').dataset.rendered")
            if training:
                stated = live_server.config["phases"]["training"][len(shown_examples)]["stated_score"]
                shown_examples.append(stated)
                assert f"example of a score of {stated}" in page.inner_text("#training-caption")
                assert page.evaluate("document.querySelector('#rating-options input:checked').value") == str(stated)
                assert page.locator("#rating-options input:enabled").count() == 0, "a stated score cannot be changed"
            if not training:
                if not given:
                    assert_fits_window(page)
                seq = keys[len(given) % len(keys)]
                for k in seq:
                    kb.press(k)
                expected = {"7": 7, "10": 10, "0": 0, "ArrowRightArrowRight": 1, "3": 3}["".join(seq)]
                assert page.evaluate("document.querySelector('#rating-options input:checked').value") == str(expected)
                given.append(expected)
            page.wait_for_function("!document.getElementById('next-button').disabled")
            kb.press("Enter")
            page.wait_for_function(f"document.body.dataset.screen !== 'view' "
                                   f"|| document.getElementById('stage').dataset.rendered !== '{marker}'")
        elif name == "questionnaire":
            page.focus("#questionnaire-title")
            kb.press("Tab")  # the first radio of the yes/no question
            kb.press("Space")
            for _ in range(6):
                kb.press("Tab")
                if page.evaluate(focused) == "questionnaire-button":
                    break
            kb.press("Enter")
            wait_screen(page, "finish", timeout=60_000)
        else:
            break
    assert shown_examples == [e["stated_score"] for e in live_server.config["phases"]["training"]] == [0, 10]
    sid = page.evaluate("document.body.dataset.sessionId")
    stored = ratings_of(live_server, sid)
    assert sorted(s for s, _, _ in stored.values()) == sorted(given)
    assert page.inner_text("#completion-code")


def test_reload_mid_study_resumes_at_the_first_unrated_trial(page: Page, live_server: LiveServer) -> None:
    page.set_viewport_size({"width": 1280, "height": 800})
    page.goto(f"{live_server.base}/s/demo")
    consent(page)
    first = run_with_mouse(page, stop_after=3)
    wait_rendered(page)
    page.reload()
    wait_screen(page, "view")
    wait_rendered(page)
    state = session(page)
    assert int(page.evaluate("document.body.dataset.trialId")) == state["next_trial_id"]
    assert state["progress"]["rated"] == 3
    assert page.evaluate("document.getElementById('training-caption').hidden") is True, "no training again"
    rest = run_with_mouse(page)
    assert not set(first) & set(rest), "a rated trial was shown again"
    sid = page.evaluate("document.body.dataset.sessionId")
    assert set(ratings_of(live_server, sid)) == set(first) | set(rest)


def test_offline_ratings_arrive_exactly_once_when_back_online(page: Page, context: BrowserContext,
                                                              live_server: LiveServer) -> None:
    page.set_viewport_size({"width": 1280, "height": 800})
    acks: list[tuple[str, int]] = []
    page.on("response", lambda r: acks.append((r.url, r.status))
            if r.request.method == "PUT" and "/rating" in r.url else None)
    page.goto(f"{live_server.base}/s/demo")
    consent(page)
    practice = sum(1 for t in session_after_consent(page)["trials"] if t["kind"] == "practice")
    run_with_mouse(page, stop_after=practice + 1)  # into the trials proper, one rated
    wait_rendered(page)
    sid = page.evaluate("document.body.dataset.sessionId")
    context.set_offline(True)
    offline_ids = [rate_current(page, 4), rate_current(page, 6)]  # the second pair was prefetched
    page.wait_for_function("document.body.dataset.pending === '2'")
    assert page.is_visible("#offline-notice")
    assert not set(offline_ids) & set(ratings_of(live_server, sid))
    page.wait_for_timeout(1500)  # a few backoff retries fail while offline
    context.set_offline(False)
    page.wait_for_function("document.body.dataset.pending === '0'", timeout=20_000)
    page.wait_for_function("document.getElementById('offline-notice').hidden")
    stored = ratings_of(live_server, sid)
    assert [stored[t][0] for t in offline_ids] == [4, 6]
    for t in offline_ids:
        ok = [s for url, s in acks if url.endswith(f"/trials/{t}/rating") and s < 300]
        assert ok == [201], f"trial {t}: acknowledged {ok}, expected exactly one 201"
    page.reload()
    wait_screen(page, "view")
    assert page.evaluate("document.body.dataset.pending") == "0"
    assert int(page.evaluate("document.body.dataset.trialId")) == session(page)["next_trial_id"]

    # the last rating made offline: the completion code waits until the server has it
    unrated = sum(1 for t in session(page)["trials"] if not t["rated"])
    run_with_mouse(page, stop_after=unrated - 1)
    wait_rendered(page)
    context.set_offline(True)
    last = rate_current(page, 9)
    wait_screen(page, "questionnaire")
    answer_questionnaire(page)
    page.click("#questionnaire-button")
    wait_screen(page, "saving")
    page.wait_for_timeout(1500)
    assert screen(page) == "saving" and not page.inner_text("#completion-code")
    assert "offline" in page.inner_text("#saving-detail")
    context.set_offline(False)
    wait_screen(page, "finish", timeout=30_000)
    assert page.inner_text("#completion-code")
    stored = ratings_of(live_server, sid)
    assert stored[last][0] == 9
    assert len(stored) == len(session(page)["trials"])


def test_a_clear_message_when_webgl_is_missing(page: Page, live_server: LiveServer) -> None:
    page.add_init_script("""(() => { const orig = HTMLCanvasElement.prototype.getContext;
        HTMLCanvasElement.prototype.getContext = function (type, ...rest) {
            return /webgl/i.test(type) ? null : orig.call(this, type, ...rest); }; })()""")
    page.goto(f"{live_server.base}/s/demo")
    consent(page)
    wait_screen(page, "check")
    message = page.inner_text("#check-message")
    assert "WebGL" in message and "hardware acceleration" in message
    assert page.locator("canvas").count() == 0, "no blank canvas"
    assert page.evaluate("localStorage.length") == 0, "no session is started for a browser that cannot take part"


def test_a_clear_message_when_the_window_is_too_small_then_it_goes_on(page: Page, live_server: LiveServer) -> None:
    page.set_viewport_size({"width": 700, "height": 450})
    page.goto(f"{live_server.base}/s/demo")
    consent(page)
    wait_screen(page, "check")
    message = page.inner_text("#check-message")
    assert "700 × 450" in message and "too small" in message
    page.set_viewport_size({"width": 1366, "height": 768})
    wait_screen(page, "instructions")


def test_the_reference_goes_on_the_side_the_server_chose(page: Page, live_server: LiveServer) -> None:
    """The demo puts the reference on the left; a counterbalanced study sends 'right' for some trials: the page
    must draw and label the reference on that side (the server records the side it chose)."""

    def flip(route: Any) -> None:
        response = route.fetch()
        body = response.json()
        for t in body.get("trials", []):
            t["reference_side"] = "right"
        route.fulfill(response=response, json=body)

    page.route("**/api/sessions/*", flip)
    page.set_viewport_size({"width": 1280, "height": 800})
    page.goto(f"{live_server.base}/s/demo")
    consent(page)
    practice = sum(1 for t in session_after_consent(page)["trials"] if t["kind"] == "practice")
    run_with_mouse(page, stop_after=practice)
    wait_rendered(page)
    trial = current_trial(page)
    assert trial is not None
    urls = page.evaluate("[document.getElementById('stage').dataset.leftUrl, "
                         "document.getElementById('stage').dataset.rightUrl]")
    assert urls == [trial["stimulus_url"], trial["reference_url"]]
    assert page.inner_text("#label-right") == "Original" and page.inner_text("#label-left") == "Processed"


def test_shrinking_the_window_during_the_study_covers_the_views_with_a_message(page: Page,
                                                                              live_server: LiveServer) -> None:
    page.set_viewport_size({"width": 1280, "height": 800})
    page.goto(f"{live_server.base}/s/demo")
    consent(page)
    wait_screen(page, "instructions")
    page.click("#instructions-button")
    wait_screen(page, "view")
    wait_rendered(page)
    assert page.is_hidden("#window-overlay")
    page.set_viewport_size({"width": 900, "height": 500})
    page.wait_for_selector("#window-overlay", state="visible")
    assert "900 × 500" in page.inner_text("#window-overlay-message")
    page.set_viewport_size({"width": 1366, "height": 768})
    page.wait_for_selector("#window-overlay", state="hidden")


def test_loading_indicator_until_both_meshes_are_in_then_the_clock_starts(page: Page, live_server: LiveServer) -> None:
    """While a pair's GLBs cannot be fetched the page shows the loading indicator (and retries), Next stays
    disabled and the trial clock does not run: response time starts once both meshes are drawn."""
    page.set_viewport_size({"width": 1280, "height": 800})
    page.goto(f"{live_server.base}/s/demo")
    consent(page)
    practice = sum(1 for t in session_after_consent(page)["trials"] if t["kind"] == "practice")
    run_with_mouse(page, stop_after=practice)  # through training and practice: trials follow one another
    wait_rendered(page)
    page.wait_for_timeout(300)  # the next pair's prefetch is done
    page.route("**/api/stimuli/*", lambda route: route.abort())
    settled = ("document.getElementById('stage').dataset.rendered "
               "|| document.getElementById('next-hint').textContent.includes('Could not load')")
    for _ in range(6):  # pairs fetched before the network broke (prefetch, training, practice) still show
        rate_current(page, 5)
        page.wait_for_function(settled)
        if not page.get_attribute("#stage", "data-rendered"):
            break
    stuck = int(page.evaluate("document.body.dataset.trialId"))
    state = page.evaluate("""({screen: document.body.dataset.screen,
        hint: document.getElementById('next-hint').textContent,
        rendered: document.getElementById('stage').dataset.rendered, trial: document.body.dataset.trialId,
        loading: !document.getElementById('stage-loading').hidden})""")
    assert state["loading"], state
    assert page.get_attribute("#stage", "data-rendered") == ""
    assert page.is_disabled("#next-button")
    assert "Could not load the shapes" in page.inner_text("#next-hint")
    page.wait_for_timeout(1200)
    page.unroute("**/api/stimuli/*")
    wait_rendered(page)
    assert int(page.evaluate("document.body.dataset.trialId")) == stuck
    rate_current(page, 2)
    page.wait_for_function("document.body.dataset.pending === '0'")
    sid = page.evaluate("document.body.dataset.sessionId")
    response_ms = dict(live_server.query("SELECT trial_id, response_time_ms FROM rating WHERE session_id = ?", sid))
    on_trial = ratings_of(live_server, sid)[stuck][1]["time_on_trial_ms"]
    assert on_trial - response_ms[stuck] >= 1500, (on_trial, response_ms[stuck])
    assert response_ms[stuck] >= 600  # the minimum viewing time counts from the first frame


def test_controls_have_accessible_names_and_visible_focus(page: Page, live_server: LiveServer) -> None:
    page.set_viewport_size({"width": 1366, "height": 768})
    page.goto(f"{live_server.base}/s/demo")
    consent(page)
    run_with_mouse(page, stop_after=0)
    wait_rendered(page)
    labels = live_server.config["scale"]["labels"]
    for value, text in labels.items():
        assert page.get_by_role("radio", name=f"{value}: {text}").count() == 1
    assert page.get_by_role("radio").count() == 11
    assert page.get_by_role("group", name="How different do the two shapes look?").count() == 1
    assert page.get_by_role("button", name="Next").count() == 1
    assert page.get_by_role("application").get_attribute("aria-label")
    assert page.get_by_role("progressbar").count() == 1
    assert "original is on the left" in page.inner_text("#view-heading")
    page.keyboard.press("5")
    outline = page.evaluate("""getComputedStyle(document.querySelector("#rating-options input[value='5'] + span"))
        .outlineStyle""")
    assert outline != "none", "the focused score has no visible focus ring"
    assert page.evaluate("document.activeElement.value") == "5"
