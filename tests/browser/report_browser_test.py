#!/usr/bin/env python3
"""The report pages (issmpc report, framework/src/run/report.cpp) in a real browser: headless Chromium
through Selenium opens report.html of a small run and of a small sweep, written by the runs themselves
(output.report's default), and checks that

  - each page loads with no console error and its tables hold the summary's numbers (the pair table's
    IAE per pair, to the last digit, from each cell's data-value);
  - a click on a column header sorts the rows by it (numbers by value), a second click reverses them;
  - every figure is drawn: each inline SVG renders to a screenshot of more than a handful of colours;
  - a case's link in the sweep's case table opens that case's own report.

Usage (ctest runs it, tests/browser_test.cmake): report_browser_test.py CLI SOURCE_DIR
Needs chromium, chromium-driver and python3-selenium (scripts/setup installs them); exits 1 on a failed
check, 2 when the browser cannot be started.
"""
import io
import json
import os
import subprocess
import sys
import tempfile

from PIL import Image
from selenium import webdriver
from selenium.webdriver.chrome.options import Options
from selenium.webdriver.chrome.service import Service
from selenium.webdriver.common.by import By

CLI, SOURCE = sys.argv[1], sys.argv[2]
MODEL = os.path.join(SOURCE, "scenarios", "models", "ph_lstm_nx7.json")
SCENARIO = f"""name: report_small
seed: 2
stages: [dataset, identification, control]
dataset: {{train_experiments: 1, validation_experiments: 1, test_experiments: 1, samples_per_experiment: 200, save: [csv]}}
identification: {{model_file: {MODEL}, washout_steps: 20}}
control:
  pairs: [lstm_observer/projected_newton, ekf/projected_newton, open_loop/projected_newton]
  start_time_s: 100
  setpoints: [7, 7.8]
  hold_time_s: [300]
  initial_input: [15.6]
"""
SWEEP = SCENARIO.replace("name: report_small", "name: report_sweep") + "sweep:\n  seed: [1, 2]\n"

failures = []


def check(ok, what):
    print(("ok    " if ok else "FAIL  ") + what)
    if not ok:
        failures.append(what)


def run(text, root, name):
    path = os.path.join(root, name + ".yaml")
    with open(path, "w") as f:
        f.write(text)
    out = subprocess.run([CLI, "run", path, "--results", os.path.join(root, "results"), "--quiet"],
                         capture_output=True, text=True)
    if out.returncode != 0:
        sys.exit("report_browser_test: the run failed: " + out.stderr)
    return out.stdout.strip().splitlines()[-1]


def browser():
    o = Options()
    for a in ["--headless=new", "--no-sandbox", "--disable-gpu", "--disable-dev-shm-usage", "--window-size=1300,1000"]:
        o.add_argument(a)
    o.binary_location = "/usr/bin/chromium"
    o.set_capability("goog:loggingPrefs", {"browser": "ALL"})
    try:
        return webdriver.Chrome(service=Service("/usr/bin/chromedriver"), options=o)
    except Exception as e:  # noqa: BLE001 - any failure to start is the same verdict
        print("report_browser_test: cannot start headless Chromium: %s" % e, file=sys.stderr)
        sys.exit(2)


def open_page(d, path):
    if not os.path.exists(path):
        check(False, "%s exists" % path)
        sys.exit(1)
    d.get("file://" + path)
    errors = [e for e in d.get_log("browser") if e.get("level") == "SEVERE"]
    check(not errors, "%s loads without console errors %s" % (os.path.relpath(path), errors or ""))


def column_values(table, col):
    return [float(r.find_elements(By.TAG_NAME, "td")[col].get_attribute("data-value"))
            for r in table.find_elements(By.CSS_SELECTOR, "tbody tr")]


def check_sorting(d, table_id, header_text):
    table = d.find_element(By.ID, table_id)
    headers = table.find_elements(By.TAG_NAME, "th")
    col = [h.text for h in headers].index(header_text)
    headers[col].click()
    up = column_values(table, col)
    check(up == sorted(up), "%s sorts ascending by '%s' (%s)" % (table_id, header_text, up[:5]))
    headers[col].click()
    down = column_values(table, col)
    check(down == sorted(up, reverse=True), "%s sorts descending by '%s' on a second click" % (table_id, header_text))


def check_figures(d, at_least):
    figures = d.find_elements(By.CSS_SELECTOR, "svg.figure")
    check(len(figures) >= at_least, "%d figures on the page (at least %d)" % (len(figures), at_least))
    for f in figures:
        d.execute_script("arguments[0].scrollIntoView();", f)
        image = Image.open(io.BytesIO(f.screenshot_as_png)).convert("RGB")
        colours = image.getcolors(maxcolors=1 << 20)
        n = len(colours) if colours else 1 << 20
        check(image.width > 100 and n > 8, "figure %s is drawn (%dx%d px, %d colours)" % (
            f.get_attribute("data-figure"), image.width, image.height, n))


def check_run_report(d, run_dir):
    summary = json.load(open(os.path.join(run_dir, "summary.json")))
    open_page(d, os.path.join(run_dir, "report.html"))
    check(summary["run_id"] in d.title, "the title names the run (%s)" % d.title)
    table = d.find_element(By.ID, "table-pairs")
    rows = {r.find_elements(By.TAG_NAME, "td")[0].text: r for r in table.find_elements(By.CSS_SELECTOR, "tbody tr")}
    for p in summary["closed_loop"]["pairs"]:
        cell = rows[p["pair"]].find_elements(By.TAG_NAME, "td")[1]
        check(float(cell.get_attribute("data-value")) == p["iae"],
              "the pair table's IAE of %s is summary.json's %r" % (p["pair"], p["iae"]))
    check_sorting(d, "table-pairs", "IAE")
    check_figures(d, 5)


def main():
    root = tempfile.mkdtemp(prefix="issmpc-report-browser-")
    run_dir = run(SCENARIO, root, "run")
    sweep_dir = run(SWEEP, root, "sweep")
    sweep_dir = sweep_dir.split(" in ", 1)[-1] if not os.path.isdir(sweep_dir) else sweep_dir
    d = browser()
    try:
        check_run_report(d, run_dir)
        sweep = json.load(open(os.path.join(sweep_dir, "sweep.json")))
        open_page(d, os.path.join(sweep_dir, "report.html"))
        check_sorting(d, "table-pairs", "iae")
        d.find_element(By.CSS_SELECTOR, "#aggregate summary").click()  # the full table, folded at first
        check_sorting(d, "table-aggregate", "mean")
        check_figures(d, 1)
        link = d.find_element(By.CSS_SELECTOR, "#table-cases a")
        target = sweep["cases"][0]["id"]
        link.click()
        check(target in d.title and d.current_url.endswith(target + "/report.html"),
              "the first case's link opens its report (%s)" % d.current_url)
        errors = [e for e in d.get_log("browser") if e.get("level") == "SEVERE"]
        check(not errors, "the case report loads without console errors")
    finally:
        d.quit()
    print("report_browser_test: %s (%d failed check(s))" % ("FAILED" if failures else "PASSED", len(failures)))
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
