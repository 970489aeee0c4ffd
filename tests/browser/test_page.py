"""The page `uplift-server` serves, in a real browser (headless Debian Chromium): each view loads
with no console error and no failed request; the explorer plots the API's numbers; a texture
submitted through the page runs to done while its progress advances, and its previews appear;
the keyboard alone reaches every control; the page works behind the bearer token.
"""

import json
import struct
import urllib.error
import urllib.parse
import urllib.request
import zlib

import pytest
from selenium.common.exceptions import NoSuchElementException, StaleElementReferenceException
from selenium.webdriver.common.action_chains import ActionChains
from selenium.webdriver.common.by import By
from selenium.webdriver.common.keys import Keys
from selenium.webdriver.support.ui import WebDriverWait

from conftest import TOKEN, shoot


def png(path, width, height, pixel):
    """Writes an 8-bit RGB PNG whose pixel (x, y) is `pixel(x, y)`."""
    rows = b"".join(b"\0" + b"".join(bytes(pixel(x, y)) for x in range(width)) for y in range(height))
    chunk = lambda kind, data: struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data))
    path.write_bytes(b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", width, height, 8, 2, 0, 0, 0))
                     + chunk(b"IDAT", zlib.compress(rows, 6)) + chunk(b"IEND", b""))
    return path


def distinct(x, y):
    """A pixel of a 2048² texture whose every pixel differs: 64 tiles of 256² gradients."""
    return (x % 256, y % 256, (x // 256) * 32 + (y // 256) * 4)


def wait(driver, condition, timeout=30, message=""):
    """Waits for `condition`; elements the page replaced meanwhile (polled rows) count as not yet."""
    return WebDriverWait(driver, timeout, poll_frequency=0.05,
                         ignored_exceptions=(NoSuchElementException, StaleElementReferenceException)
                         ).until(lambda d: condition(d), message)


def console_errors(driver, allow=()):
    """SEVERE console entries (failed loads among them), less those containing an `allow` text."""
    return [e for e in driver.get_log("browser")
            if e["level"] == "SEVERE" and not any(a in e["message"] for a in allow)]


def failed_requests(driver, allow=()):
    """Resources this page loaded with a status of 400 or more (the Resource Timing entries)."""
    entries = driver.execute_script(
        "return performance.getEntriesByType('resource').map(e => [e.name, e.responseStatus || 0])")
    return [(u, s) for u, s in entries if s >= 400 and s not in allow]


def plotted(driver, query):
    """The explorer's plotted spectra once they answer `query` (a fragment of the query string)."""
    wait(driver, lambda d: query in (d.find_element(By.ID, "ex-plotted").get_attribute("data-query") or ""),
         message=f"the explorer never plotted {query}")
    out = driver.find_element(By.ID, "ex-plotted")
    return json.loads(out.get_attribute("value")), out.get_attribute("data-query")


def close(a, b, tol):
    assert len(a) == len(b)
    worst = max(abs(x - y) for x, y in zip(a, b))
    assert worst <= tol, f"largest difference {worst}"


def open_view(driver, url, view):
    """Loads the page afresh on `view` (from a blank page: the same URL again would only scroll)."""
    driver.get("about:blank")
    driver.get(f"{url}/#{view}")
    wait(driver, lambda d: d.find_element(By.ID, f"view-{view}").is_displayed())


VIEW_READY = {
    "models": lambda d: d.find_elements(By.CSS_SELECTOR, "#models-list article.model"),
    "explorer": lambda d: d.find_element(By.ID, "ex-mismatch-data").get_attribute("data-query"),
    "jobs": lambda d: "Page" in d.find_element(By.ID, "job-page").text,
}


@pytest.mark.parametrize("view", ["models", "explorer", "jobs"])
def test_each_view_loads_with_no_error(driver, server, screenshots, view):
    open_view(driver, server.url, view)
    wait(driver, VIEW_READY[view], message=f"the {view} view never filled in")
    assert console_errors(driver) == []
    assert failed_requests(driver) == []
    if view == "models":
        cards = driver.find_elements(By.CSS_SELECTOR, "#models-list article.model")
        assert [c.find_element(By.TAG_NAME, "h3").text.split()[0] for c in cards] == ["tcs", "p3"]
        listing = server.get_json("/v1/models")["models"]
        for card, m in zip(cards, listing):
            text = card.text
            kept = m["report"]["constraints_kept"]
            for figure in [m["gamut"], f"{kept} of {m['report']['constraints_given']}", m["config"]["field"],
                           f"{m['base_cells']}³ cells", f"{m['nodes']} nodes", "Cached spectra", "KiB"]:
                assert figure in text, (m["id"], figure)
    if screenshots and view in ("models",):
        shoot(driver, screenshots / f"page-{view}.png")


def test_the_explorer_plots_the_apis_numbers(driver, server, screenshots):
    open_view(driver, server.url, "explorer")
    hexbox = driver.find_element(By.ID, "ex-hex")
    hexbox.clear()
    hexbox.send_keys("#3c78b4", Keys.TAB)
    page, query = plotted(driver, "rgb=60%2C120%2C180")
    assert "illuminants=D65%2CA%2CF11%2CLED-B3" in query, query
    api = server.get_json("/v1/models/tcs/uplift?rgb=60,120,180&encoding=srgb8")
    close(page["spectra"]["model"], api["spectra"][0], 1e-6)
    assert page["wavelengths"] == api["wavelengths"]
    cmp = server.get_json(f"/v1/models/tcs/compare?{query}")
    close(page["spectra"]["sigmoid"], cmp["spectra"][1]["spectrum"], 1e-12)
    assert "constraint" not in page["spectra"]
    # The swatch table: one row per light, the API's ΔE2000 in it.
    rows = driver.find_elements(By.CSS_SELECTOR, "#ex-swatches tbody tr")
    assert [r.find_element(By.TAG_NAME, "th").text for r in rows] == ["D65", "A", "F11", "LED-B3"]
    for row, light in zip(rows, cmp["lights"]):
        shown = float(row.find_elements(By.CSS_SELECTOR, "td.num")[0].text)
        assert abs(shown - light["differences"][0]["delta_e2000"]) <= 0.005

    # A constraint of the model: its stored spectrum is plotted too, as the API gives it.
    detail = server.get_json("/v1/models/tcs")
    k = detail["constraint_names"].index("TCS03")
    driver.find_element(By.ID, "ex-constraint-pick").send_keys("TCS03")
    rgb = ",".join(str(float(f"{v:.8f}")) for v in detail["constraint_rgb"][k])
    page, query = plotted(driver, "encoding=linear")
    assert f"rgb={urllib.parse.quote(rgb)}" in query, (rgb, query)
    cmp = server.get_json(f"/v1/models/tcs/compare?{query}")
    assert cmp["constraint"]["name"] == "TCS03" and cmp["constraint"]["in_leaf"]
    for s in cmp["spectra"]:
        close(page["spectra"][s["method"]], s["spectrum"], 1e-12)
    close(page["spectra"]["model"], page["spectra"]["constraint"], 2e-3)
    assert "TCS03" in driver.find_element(By.ID, "ex-constraint").text

    # The mismatch region the page drew is the API's.
    wait(driver, lambda d: "encoding=linear" in d.find_element(By.ID, "ex-mismatch-data").get_attribute("data-query"))
    region = json.loads(driver.find_element(By.ID, "ex-mismatch-data").get_attribute("value"))
    mq = driver.find_element(By.ID, "ex-mismatch-data").get_attribute("data-query")
    api = server.get_json(f"/v1/models/tcs/mismatch?{mq}")
    assert region["boundary"] == [[p["lab"]["a"], p["lab"]["b"]] for p in api["boundary"]]
    assert region["answer"] == api["answer"]["lab"] and region["extent"] == api["extent"]
    assert console_errors(driver) == [] and failed_requests(driver) == []
    if screenshots:
        shoot(driver, screenshots / "page-explorer.png")


def test_a_colour_with_no_mismatch_region_still_gets_its_spectra(driver, server):
    """P3's pure green: no reflectance in [0, 1] has it, so the region is refused (422) while the
    spectra are drawn, and the page says why."""
    open_view(driver, server.url, "explorer")
    wait(driver, VIEW_READY["explorer"])
    driver.get_log("browser")  # (this view's earlier entries are not this test's)
    driver.find_element(By.ID, "ex-model").send_keys("p3")
    hexbox = driver.find_element(By.ID, "ex-hex")
    hexbox.clear()
    hexbox.send_keys("#00ff00", Keys.TAB)
    page, query = plotted(driver, "rgb=0%2C255%2C0")
    assert page["model"] == "p3"
    api = server.get_json("/v1/models/p3/uplift?rgb=0,255,0&encoding=srgb8")
    close(page["spectra"]["model"], api["spectra"][0], 1e-6)
    note = driver.find_element(By.ID, "ex-mismatch-note")
    wait(driver, lambda d: "No mismatch region" in note.text, message=note.text)
    assert "object-colour solid" in note.text
    assert [u for u, s in failed_requests(driver)] and all(
        "/mismatch?" in u and s == 422 for u, s in failed_requests(driver))
    assert console_errors(driver, allow=["status of 422"]) == []


def test_an_image_pixel_clicked_or_picked_by_keyboard_gives_its_colour(driver, server, tmp_path):
    open_view(driver, server.url, "explorer")
    image = png(tmp_path / "quad.png", 4, 4, lambda x, y: (200, 30, 40) if x < 2 else (20, 160, 90))
    driver.find_element(By.ID, "ex-image").send_keys(str(image))
    canvas = driver.find_element(By.ID, "ex-canvas")
    wait(driver, lambda d: canvas.is_displayed() and canvas.size["width"] > 0)
    # The right half of the image is (20, 160, 90): click at three quarters of its width.
    driver.execute_script("""
        const c = arguments[0], r = c.getBoundingClientRect();
        c.dispatchEvent(new MouseEvent('click', {clientX: r.left + r.width * 0.8, clientY: r.top + r.height * 0.5, bubbles: true}));
    """, canvas)
    page, _ = plotted(driver, "rgb=20%2C160%2C90")
    assert driver.find_element(By.ID, "ex-hex").get_attribute("value") == "#14a05a"
    api = server.get_json("/v1/models/tcs/uplift?rgb=20,160,90&encoding=srgb8")
    close(page["spectra"]["model"], api["spectra"][0], 1e-6)

    # An image dropped on the page (from any view) opens in the explorer; Enter on the focused
    # image picks the pixel under its keyboard cursor (the centre at first).
    open_view(driver, server.url, "models")
    driver.execute_script("""
        const c = document.createElement('canvas'); c.width = 3; c.height = 3;
        const g = c.getContext('2d'); g.fillStyle = 'rgb(90, 40, 200)'; g.fillRect(0, 0, 3, 3);
        c.toBlob(blob => {
            const t = new DataTransfer();
            t.items.add(new File([blob], 'dropped.png', {type: 'image/png'}));
            document.body.dispatchEvent(new DragEvent('drop', {dataTransfer: t, bubbles: true, cancelable: true}));
        });
    """)
    canvas = wait(driver, lambda d: d.find_element(By.ID, "ex-canvas").is_displayed()
                  and d.find_element(By.ID, "ex-canvas").get_attribute("width") == "3"
                  and d.find_element(By.ID, "ex-canvas"))
    canvas.send_keys(Keys.ENTER)
    page, _ = plotted(driver, "rgb=90%2C40%2C200")
    api = server.get_json("/v1/models/tcs/uplift?rgb=90,40,200&encoding=srgb8")
    close(page["spectra"]["model"], api["spectra"][0], 1e-6)
    assert console_errors(driver) == [] and failed_requests(driver) == []


def test_a_texture_submitted_through_the_page_runs_to_done(driver, server, screenshots, tmp_path):
    open_view(driver, server.url, "jobs")
    wait(driver, VIEW_READY["jobs"])
    # Four million distinct colours and every output, so the job takes seconds (many polls at
    # 250 ms): 1024² took less than one poll once the encode got faster.
    size = 2048
    texture = png(tmp_path / "ramp.png", size, size, distinct)
    driver.find_element(By.ID, "job-file").send_keys(str(texture))
    driver.find_element(By.ID, "job-submit").click()
    bar = driver.find_element(By.ID, "job-progress")
    wait(driver, lambda d: bar.get_attribute("data-state") in ("done", "failed", "cancelled"), timeout=150,
         message="the job did not finish")
    assert bar.get_attribute("data-state") == "done", driver.find_element(By.ID, "job-error").text
    seen = json.loads(bar.get_attribute("data-seen"))
    assert seen == sorted(seen) and seen[-1] == 1.0, seen
    assert any(0 < p < 1 for p in seen), f"the progress display never showed a value between 0 and 1: {seen}"
    # The previews, side by side, and the heat map, loaded as images.
    wait(driver, lambda d: d.find_element(By.ID, "job-previews-box").is_displayed())
    loaded = "return arguments[0].complete && arguments[0].naturalWidth"
    for img in ["job-left", "job-right", "job-heat"]:
        wait(driver, lambda d: d.execute_script(loaded, d.find_element(By.ID, img)) == size, message=img)
    left = driver.find_element(By.ID, "job-left").get_attribute("data-artifact")
    right = driver.find_element(By.ID, "job-right").get_attribute("data-artifact")
    assert left == "ramp.D65.png" and right == "ramp.F11.png"
    driver.find_element(By.ID, "job-light").send_keys("A")
    wait(driver, lambda d: d.find_element(By.ID, "job-right").get_attribute("data-artifact") == "ramp.A.png")
    names = driver.find_element(By.ID, "job-artifacts").text
    assert "ramp.spectral.exr" in names and "ramp.delta-e2000-F11.png" in names
    row = driver.find_element(By.CSS_SELECTOR, "#job-table tbody tr.selected")
    assert "done" in row.text
    assert console_errors(driver) == [] and failed_requests(driver) == []
    if screenshots:
        driver.execute_script("window.scrollTo(0, 0)")
        shoot(driver, screenshots / "page-jobs.png")


def submit(server, path, query="outputs=previews"):
    """Submits a texture through the API (not the page); answers its job id."""
    req = urllib.request.Request(f"{server.url}/v1/jobs?name={path.name}&{query}", data=path.read_bytes(),
                                 method="POST", headers={"Content-Type": "application/octet-stream"})
    with urllib.request.urlopen(req, timeout=30) as r:
        return json.load(r)["id"]


def test_the_job_list_pages_and_a_queued_job_cancels(driver, server, tmp_path):
    open_view(driver, server.url, "jobs")
    wait(driver, VIEW_READY["jobs"])
    listed = server.get_json("/v1/jobs?per_page=1")["total"]
    texture = png(tmp_path / "tiny.png", 8, 8, lambda x, y: (x * 30, y * 30, 100))
    for _ in range(max(0, 11 - listed)):
        submit(server, texture)
    driver.refresh()
    wait(driver, lambda d: "of 2" in d.find_element(By.ID, "job-page").text, message="no second page")
    driver.find_element(By.ID, "job-next").click()
    wait(driver, lambda d: d.find_element(By.ID, "job-page").text.startswith("Page 2"))
    assert driver.find_element(By.ID, "job-next").get_attribute("disabled") is not None
    driver.find_element(By.ID, "job-prev").click()
    wait(driver, lambda d: d.find_element(By.ID, "job-page").text.startswith("Page 1"))
    # One job at a time (the default): while a large job runs the next waits; the page cancels
    # the waiting one, then the running one.
    big = png(tmp_path / "big.png", 2048, 2048, distinct)
    slow = "outputs=exr,previews,heatmap&compression=piz"  # seconds of work, even in a release build
    running = submit(server, big, slow)
    queued = submit(server, big, slow)
    for job in [queued, running]:
        # (Clicked as soon as found: the rows are rebuilt on every poll.)
        wait(driver, lambda d: d.find_element(By.CSS_SELECTOR, f'[data-focus-key="cancel-{job}"]').click() or True,
             message="the job has no cancel button")
        wait(driver, lambda d: server.get_json(f"/v1/jobs/{job}")["state"] == "cancelled", message="not cancelled")
        wait(driver, lambda d: "cancelled" in d.find_element(By.CSS_SELECTOR, f'tr[data-job="{job}"]').text)
    assert console_errors(driver) == [] and failed_requests(driver) == []


# A control's stable name (rows the page rebuilds keep theirs), and the visible, enabled,
# focusable controls of the page.
KEY = "const key = e => e.tagName + '#' + (e.dataset.focusKey || e.id || e.getAttribute('aria-label') || e.textContent.trim().slice(0, 40));"
INTERACTIVE = KEY + """
const all = [...document.querySelectorAll('button, input, select, textarea, summary, a[href], [tabindex]')];
const shown = all.filter(e => !e.disabled && e.tabIndex >= 0 && e.getClientRects().length > 0
                         && !e.closest('[hidden]') && !e.closest('dialog:not([open])')
                         && getComputedStyle(e).visibility !== 'hidden');
return shown.map(key);
"""
ACTIVE = KEY + "const a = document.activeElement; return [key(a), getComputedStyle(a).outlineStyle];"


def test_the_keyboard_alone_reaches_every_control(driver, server):
    driver.get(f"{server.url}/#models")
    wait(driver, VIEW_READY["models"])
    # Views switch from the keyboard: focus the first tab, then the arrow keys.
    for _ in range(10):
        ActionChains(driver).send_keys(Keys.TAB).perform()
        if driver.switch_to.active_element.get_attribute("id") == "tab-models":
            break
    assert driver.switch_to.active_element.get_attribute("id") == "tab-models"
    for view, ready in [("models", None), ("explorer", "explorer"), ("jobs", "jobs")]:
        if view != "models":
            ActionChains(driver).send_keys(Keys.ARROW_RIGHT).perform()
        wait(driver, lambda d: d.find_element(By.ID, f"view-{view}").is_displayed())
        assert driver.find_element(By.ID, f"tab-{view}").get_attribute("aria-selected") == "true"
        assert driver.switch_to.active_element.get_attribute("id") == f"tab-{view}"
        if ready:
            wait(driver, VIEW_READY[ready])
        controls = set(driver.execute_script(INTERACTIVE))
        reached = set()
        outlines = set()
        for _ in range(3 * len(controls) + 10):
            key, outline = driver.execute_script(ACTIVE)
            if key in controls:
                reached.add(key)
                outlines.add(outline)
            if reached == controls:
                break
            ActionChains(driver).send_keys(Keys.TAB).perform()
        missed = sorted(controls - reached)
        assert missed == [], f"{view}: never focused by Tab: {missed}"
        assert "none" not in outlines, f"{view}: a focused control shows no focus ring"
        # Back to the tab list for the next view (as Shift+Tab would, in fewer steps).
        driver.execute_script("document.getElementById(arguments[0]).focus()", f"tab-{view}")
    assert console_errors(driver) == []


def test_the_page_works_behind_the_bearer_token(fresh_driver, token_server):
    d = fresh_driver
    url = token_server.url
    # The API refuses calls without it; the page itself loads without it.
    with pytest.raises(urllib.error.HTTPError) as refused:
        token_server.get_json("/v1/models")
    assert refused.value.code == 401
    d.get(f"{url}/#models")
    dialog = d.find_element(By.ID, "token-dialog")
    wait(d, lambda _: dialog.get_attribute("open") is not None, message="the page never asked for the token")
    box = d.find_element(By.ID, "token-input")
    box.send_keys("wrong", Keys.ENTER)
    wait(d, lambda _: d.find_element(By.ID, "token-error").is_displayed(), message="a wrong token was not refused")
    box.send_keys(TOKEN, Keys.ENTER)
    wait(d, VIEW_READY["models"])
    assert d.execute_script("return sessionStorage.getItem('uplift.token')") == TOKEN
    # Every view now works without asking again, and the token is in no URL.
    for view in ["explorer", "jobs", "models"]:
        d.find_element(By.ID, f"tab-{view}").click()
        if view != "jobs":
            wait(d, VIEW_READY[view])
        assert dialog.get_attribute("open") is None
    d.refresh()
    wait(d, VIEW_READY["models"])
    dialog = d.find_element(By.ID, "token-dialog")
    assert dialog.get_attribute("open") is None, "asked again after a reload"
    urls = d.execute_script("return [location.href, ...performance.getEntriesByType('resource').map(e => e.name)]")
    assert not [u for u in urls if TOKEN in urllib.parse.unquote(u)]
    # The job view on a server without --jobs says so (asking nothing of the absent routes).
    d.find_element(By.ID, "tab-jobs").click()
    wait(d, lambda _: d.find_element(By.ID, "jobs-off").is_displayed())
    # The only errors: the refused attempts before the token was given (401).
    assert console_errors(d, allow=["status of 401"]) == []
    assert failed_requests(d) == []  # (since the reload: the token was stored)
