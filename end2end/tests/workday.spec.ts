// A day of labeling (issue 20, "done when"): an evaluator labels 30 items of a 40-item study
// keyboard-only at 1440×900 — no mouse event, no scroll — with every change visible and the
// next item shown at once (fetched ahead; the key-to-painted time is measured and written to
// test-results/item-switch.json); axe finds nothing on the item screen; on a phone the same
// evaluator labels 5 items by tapping with no sideways scrolling; and the evaluator's own
// shortcuts (remapped, or off) are the ones the item screen obeys.
// Runs after labeling.spec.ts, whose first test created the researcher "rhea".
import { test, expect, Page } from "@playwright/test";
import { PASSWORD, signIn, output } from "./support";
import AxeBuilder from "@axe-core/playwright";
import fs from "fs";
import path from "path";

const STUDY_FILE = path.join(__dirname, "../../fixtures/studies/e2e-40.json");
const ITEMS = 40;

test.describe.configure({ mode: "serial" });

let studyUrl = "";

async function live(page: Page, position: number) {
  await expect(page.locator(`section.item[data-position="${position}"]`)).toHaveAttribute("data-hydrated", "true");
}

test("a researcher imports a 40-item study for one evaluator", async ({ page }) => {
  await signIn(page, "rhea");
  await page.goto("/studies/new");
  await page.fill("#upload-form input[name=name]", "workday");
  await page.fill("#upload-form input[name=overlap]", "0.1");
  await page.setInputFiles("#upload-form input[name=files]", STUDY_FILE);
  await page.click("#upload-form button[type=submit]");
  await expect(page).toHaveURL(/\/studies\/\d+$/);
  studyUrl = new URL(page.url()).pathname;
  await expect(page.locator("#study-items")).toHaveText(String(ITEMS));
  await page.goto("/people");
  await page.fill("#new-account input[name=name]", "kim");
  await page.fill("#new-account input[name=password]", PASSWORD);
  await page.click("#new-account button[type=submit]");
  await expect(page.locator("#people")).toContainText("kim");
  await page.goto(studyUrl);
  await page.selectOption("#assign-form select[name=evaluator]", "kim");
  await page.selectOption("#assign-form select[name=role]", "primary");
  await page.click("#assign-form button[type=submit]");
  await expect(page.locator("#assignees")).toContainText("kim");
});

test("30 items keyboard-only at 1440×900: no mouse, no scroll, every change shown, the next item at once", async ({ page }) => {
  test.setTimeout(300_000);
  await page.setViewportSize({ width: 1440, height: 900 });
  await signIn(page, "kim");
  await page.goto(`${studyUrl}/items/0`);
  await live(page, 0);
  // Counted from here: any pointer event or scroll the run causes.
  await page.evaluate(() => {
    const w = window as unknown as { pointerEvents: number; scrolls: number };
    w.pointerEvents = 0;
    w.scrolls = 0;
    for (const kind of ["mousedown", "click", "wheel", "pointerdown", "touchstart"]) {
      window.addEventListener(kind, (e) => { if (e.isTrusted) w.pointerEvents++; }, true);
    }
    // The page itself: the app may scroll its own panes (the transcript to its latest turn).
    window.addEventListener("scroll", (e) => { if (e.target === document) w.scrolls++; }, true);
  });
  // The first entry opens the guidelines; Esc closes them.
  await expect(page.locator("#guidelines")).toBeVisible();
  await page.keyboard.press("Escape");
  await expect(page.locator("#guidelines")).toBeHidden();

  const axe = await new AxeBuilder({ page }).analyze();
  const found = axe.violations.map((v) => `${v.id} (${v.impact}): ${v.nodes.map((n) => n.target.join(" ")).slice(0, 3).join(", ")}`);
  expect(found, "axe on the item screen").toEqual([]);

  // Which item fetches happen after a key press: a switch served from the copy fetched ahead
  // makes none for its item.
  let target = -1;
  const lateFetches = new Set<number>();
  // When the last label save and each item's last fetch were answered: the next item is
  // ready ahead once its fetch was answered after the last save of the current one.
  let lastSave = 0;
  const lastItem = new Map<number, number>();
  page.on("request", (request) => {
    const m = /position=(\d+)/.exec(request.postData() ?? "");
    if (request.url().endsWith("/api/item") && m && Number(m[1]) === target) lateFetches.add(target);
  });
  page.on("response", (response) => {
    const url = response.url();
    if (url.endsWith("/api/save_label")) lastSave = Date.now();
    const m = /position=(\d+)/.exec(response.request().postData() ?? "");
    if (url.endsWith("/api/item") && m) lastItem.set(Number(m[1]), Date.now());
  });
  const switches: number[] = [];
  for (let k = 0; k < 30; k++) {
    await live(page, k);
    const pressed = page.locator('button[aria-pressed="true"]');
    if (k % 3 === 0) {
      await page.keyboard.press("a");
    } else if (k % 3 === 1) {
      for (const key of ["c", "i", "1", "u"]) await page.keyboard.press(key);
      await expect(output(page, 2).locator("fieldset.categories input:checked")).toHaveCount(1);
    } else {
      for (const key of ["3", "i", "4", "1", "c", "u"]) await page.keyboard.press(key);
      await expect(output(page, 3).locator("fieldset.categories input:checked")).toHaveCount(1);
    }
    await expect(pressed).toHaveCount(3);
    await expect(page.locator('p.save[data-status="saved"]')).toHaveCount(3);
    await expect(page.locator("#progress-text")).toHaveText(`${k + 1} of ${ITEMS} items labelled`);
    if (k === 29) break;
    // An evaluator reads before moving on, longer than the next item takes to arrive ahead
    // (on a loaded machine a debug server may take a while: wait for it, then press).
    await page.waitForTimeout(100);
    await expect.poll(() => (lastItem.get(k + 1) ?? 0) > lastSave, { timeout: 15_000 }).toBe(true);
    // Key to the next item painted and live: the keydown's own time stamp to the first frame
    // after the new item's screen is hydrated.
    const measured = page.evaluate((next) => new Promise<number>((resolve) => {
      window.addEventListener("keydown", (event) => {
        const start = event.timeStamp;
        const check = () => {
          const s = document.querySelector(`section.item[data-position="${next}"][data-hydrated="true"]`);
          if (s) requestAnimationFrame(() => resolve(performance.now() - start));
          else requestAnimationFrame(check);
        };
        check();
      }, { once: true, capture: true });
    }), k + 1);
    await page.waitForTimeout(20);
    target = k + 1;
    await page.keyboard.press("n");
    switches.push(await measured);
    target = -1;
    await expect(page).toHaveURL(new RegExp(`/items/${k + 1}$`));
  }
  const counts = await page.evaluate(() => {
    const w = window as unknown as { pointerEvents: number; scrolls: number };
    return { pointer: w.pointerEvents, scrolls: w.scrolls, y: window.scrollY };
  });
  expect(counts).toEqual({ pointer: 0, scrolls: 0, y: 0 });
  const sorted = [...switches].sort((a, b) => a - b);
  const p = (q: number) => sorted[Math.min(sorted.length - 1, Math.ceil(q * sorted.length) - 1)];
  const fetchedAhead = switches.length - lateFetches.size;
  const report = {
    switches: switches.length, fetched_ahead: fetchedAhead,
    p50_ms: p(0.5), p95_ms: p(0.95), max_ms: sorted[sorted.length - 1], all_ms: switches,
  };
  fs.writeFileSync(path.join(__dirname, "../test-results/item-switch.json"), JSON.stringify(report, null, 1));
  console.log(`item switch: p50 ${report.p50_ms.toFixed(1)} ms, p95 ${report.p95_ms.toFixed(1)} ms over ${switches.length}, ${fetchedAhead} fetched ahead`);
  expect(fetchedAhead, "every next item was fetched ahead").toBe(switches.length);
  await page.screenshot({ path: "end2end/test-results/workday-1440.png" });
});

test("on a phone the evaluator labels 5 items by tapping, never scrolling sideways", async ({ browser }) => {
  const context = await browser.newContext({ viewport: { width: 390, height: 844 }, hasTouch: true, isMobile: true });
  const page = await context.newPage();
  await signIn(page, "kim");
  for (let k = 30; k < 35; k++) {
    await page.goto(`${studyUrl}/items/${k}`);
    await live(page, k);
    for (const d of [1, 2, 3]) {
      await output(page, d).locator('button[data-label="correct"]').tap();
      await expect(output(page, d).locator("p.save")).toHaveAttribute("data-status", "saved");
    }
    await expect(page.locator("#progress-text")).toHaveText(`${k + 1} of ${ITEMS} items labelled`);
    expect(await page.evaluate(() => document.scrollingElement!.scrollWidth), `item ${k}`).toBeLessThanOrEqual(390);
  }
  await page.screenshot({ path: "end2end/test-results/workday-390.png", fullPage: true });
  await context.close();
});

test("the item screen obeys the evaluator's own keys, and none when they are off", async ({ page }) => {
  await signIn(page, "kim");
  await page.goto("/settings");
  await expect(page.locator("#shortcuts")).toBeVisible();
  await page.fill('input[name="keys[0]"]', "i");
  await page.click('#shortcuts button[type=submit]:not([name])');
  await expect(page.locator("p.error")).toContainText("“i” is given to both");
  await page.fill('input[name="keys[0]"]', "k");
  await page.fill('input[name="keys[7]"]', "Alt+n");
  await page.click('#shortcuts button[type=submit]:not([name])');
  await expect(page.locator("#shortcuts-saved")).toBeVisible();
  await page.screenshot({ path: "end2end/test-results/settings.png", fullPage: true });

  await page.goto(`${studyUrl}/items/35`);
  await live(page, 35);
  await expect(page.locator("#item-keys")).toContainText("Alt+n");
  await page.keyboard.press("c");
  await expect(page.locator('button[aria-pressed="true"]')).toHaveCount(0);
  await page.keyboard.press("k");
  await expect(output(page, 1).locator('button[data-label="correct"]')).toHaveAttribute("aria-pressed", "true");
  await page.keyboard.press("n");
  await expect(page).toHaveURL(/\/items\/35$/);
  await page.keyboard.press("Alt+n");
  await expect(page).toHaveURL(/\/items\/36$/);

  await page.goto("/settings");
  await page.locator('#shortcuts input[name="enabled"]').uncheck();
  await page.click('#shortcuts button[type=submit]:not([name])');
  await expect(page.locator("#shortcuts-saved")).toBeVisible();
  await page.goto(`${studyUrl}/items/36`);
  await live(page, 36);
  await expect(page.locator("#shortcuts-off")).toBeVisible();
  for (const key of ["k", "c", "a", "2", "Alt+n", "ArrowRight"]) await page.keyboard.press(key);
  await expect(page.locator('button[aria-pressed="true"]')).toHaveCount(0);
  await expect(page).toHaveURL(/\/items\/36$/);

  await page.goto("/settings");
  await page.click('#shortcuts button[name="reset"]');
  await expect(page.locator("#shortcuts-saved")).toBeVisible();
  await expect(page.locator('input[name="keys[0]"]')).toHaveValue("c");
  await expect(page.locator('#shortcuts input[name="enabled"]')).toBeChecked();
});
