// The whole labeling workflow in Chromium, as people use it: a researcher creates the first
// account, uploads a study and creates and assigns evaluators; the primary evaluator labels
// with the keyboard only, undoes, reloads mid-item and finds everything saved, and cannot
// open researcher pages; a second evaluator sees only the overlap subset. Every HTML and JSON
// response an evaluator receives is scanned for system names.
import { test, expect, Page, Response } from "@playwright/test";
import { PASSWORD, signIn, output } from "./support";
import path from "path";
import { execFileSync } from "child_process";

const STUDY_FILE = path.join(__dirname, "../../fixtures/studies/e2e.json");
const SYSTEMS = ["proposed", "baseline", "coreqa"];

test.describe.configure({ mode: "serial" });

let studyUrl = "";
/** The items of the second evaluator's queue (the overlap subset), as paths. */
let overlapPaths: string[] = [];

async function signOut(page: Page) {
  await page.click("form.logout button");
  await expect(page.locator("#login-form")).toBeVisible();
}

/** Collects the text of every HTML/JSON response the page receives. */
function recordResponses(page: Page): string[] {
  const bodies: string[] = [];
  page.on("response", async (response: Response) => {
    const type = response.headers()["content-type"] ?? "";
    if (/text\/html|json|text\/plain/.test(type)) {
      try {
        bodies.push(`${response.url()}\n${await response.text()}`);
      } catch {
        // A body that navigation discarded is not readable; nothing reached the page then.
      }
    }
  });
  return bodies;
}

/** Waits for the item screen to be live; closes the guidelines if they opened by themselves
 * (an evaluator's first entry) and says whether they had. */
async function hydratedItem(page: Page): Promise<boolean> {
  await expect(page.locator("section.item")).toHaveAttribute("data-hydrated", "true");
  const guidelines = page.locator("#guidelines");
  if (!(await guidelines.isVisible())) return false;
  await expect(page.locator("#guidelines-sheet")).toBeFocused();
  await page.keyboard.press("Escape");
  await expect(guidelines).toBeHidden();
  return true;
}

/** The elements that reach past the viewport's right edge (for a failing width check). */
async function wideElements(page: Page): Promise<string> {
  return page.evaluate(() => {
    const wide: string[] = [];
    for (const e of Array.from(document.querySelectorAll("body *"))) {
      const r = e.getBoundingClientRect();
      if (r.right > window.innerWidth + 0.5 && r.width > 0) {
        wide.push(`${e.tagName.toLowerCase()}${e.id ? "#" + e.id : ""}.${e.className} (${Math.round(r.right)})`);
      }
    }
    return "too wide: " + wide.slice(0, 8).join(", ");
  });
}

/** The number of items the progress line counts as labelled. */
async function labelledItems(page: Page): Promise<number> {
  return Number((await page.locator("#progress-text").textContent())!.split(" ")[0]);
}

test("a researcher sets up the workbench, imports a study and assigns evaluators", async ({ page }) => {
  await page.goto("/setup");
  await page.fill("#setup-form input[name=name]", "rhea");
  await page.fill("#setup-form input[name=password]", PASSWORD);
  await page.fill("#setup-form input[name=confirm]", PASSWORD);
  await page.click("#setup-form button[type=submit]");
  await expect(page.locator("#who-am-i")).toContainText("rhea (researcher)");

  // The status panel is the researcher's: a real server-function round trip to SQLite.
  await page.goto("/");
  await expect(page.locator("section.status")).toHaveAttribute("data-hydrated", "true");
  // Issue 21, 8: the studies come first; the database status is folded below them.
  await page.locator("#database-status summary").click();
  await expect(page.locator("#schema-version")).not.toBeEmpty();
  const before = await page.locator("#checked-at").getAttribute("datetime");
  const statusAnswer = page.waitForResponse(
    (r) => r.url().endsWith("/api/status") && r.request().method() === "POST",
  );
  await page.locator("#refresh-status").click();
  const status = await (await statusAnswer).json();
  expect(status.schema_version).toBeGreaterThan(0);
  expect(status.tables.map((t: { table: string }) => t.table)).toContain("labels");
  await expect(page.locator("#refresh-count")).toHaveText("refreshed 1 times");
  await expect(page.locator("#checked-at")).toHaveAttribute("datetime", status.checked_at);
  expect(status.checked_at).not.toBe(before);

  await page.goto("/studies/new");
  await page.fill("#upload-form input[name=name]", "e2e study");
  await page.fill("#upload-form input[name=overlap]", "0.25");
  await page.setInputFiles("#upload-form input[name=files]", STUDY_FILE);
  await page.click("#upload-form button[type=submit]");
  await expect(page).toHaveURL(/\/studies\/\d+$/);
  studyUrl = new URL(page.url()).pathname;
  await expect(page.locator("#study-items")).toHaveText("12");
  await expect(page.locator("#study-overlap")).toContainText("3 items");

  // A bad upload names the problem and writes nothing.
  await page.goto("/studies/new");
  await page.fill("#upload-form input[name=name]", "broken");
  await page.fill("#upload-form input[name=overlap]", "0.2");
  await page.fill("#upload-form input[name=seed]", "7");
  await page.setInputFiles("#upload-form input[name=files]", {
    name: "broken.json",
    mimeType: "application/json",
    buffer: Buffer.from('{"items": [}'),
  });
  await page.click("#upload-form button[type=submit]");
  await expect(page.locator("#upload-error")).toContainText("broken.json:1: not an evaluation set");
  // Issue 21, 6: the form keeps what was typed.
  await expect(page.locator("#upload-form input[name=name]")).toHaveValue("broken");
  await expect(page.locator("#upload-form input[name=overlap]")).toHaveValue("0.2");
  await expect(page.locator("#upload-form input[name=seed]")).toHaveValue("7");

  await page.goto("/people");
  for (const name of ["eva", "sam"]) {
    await page.fill("#new-account input[name=name]", name);
    await page.fill("#new-account input[name=password]", PASSWORD);
    await page.click("#new-account button[type=submit]");
    await expect(page.locator("#people")).toContainText(name);
  }

  await page.goto(studyUrl);
  await page.selectOption("#assign-form select[name=evaluator]", "eva");
  await page.selectOption("#assign-form select[name=role]", "primary");
  await page.click("#assign-form button[type=submit]");
  await expect(page.locator("#assignees")).toContainText("eva");
  await page.selectOption("#assign-form select[name=evaluator]", "sam");
  await page.selectOption("#assign-form select[name=role]", "second");
  await page.click("#assign-form button[type=submit]");
  await expect(page.locator("#assignees")).toContainText("sam");
  await signOut(page);
});

test("the primary evaluator labels with the keyboard, undoes and reloads without losing anything", async ({ page }) => {
  const bodies = recordResponses(page);
  await signIn(page, "eva");
  await expect(page.locator("#assignments")).toContainText("0 of 12 items labelled");
  await page.click("#assignments a.continue");
  // Issue 20, 10: the guidelines open by themselves on the first entry (Esc closed them);
  // `?` opens them again, and no other key acts while they are open.
  expect(await hydratedItem(page)).toBe(true);
  await page.keyboard.press("?");
  await expect(page.locator("#guidelines")).toBeVisible();
  await expect(page.locator("#guidelines")).toContainText("copied from empty database cell");
  await expect(page.locator("#guidelines-title")).toBeInViewport();
  await page.screenshot({ path: "end2end/test-results/guidelines.png" });
  await page.keyboard.press("c");
  await expect(page.locator('button[data-label="correct"][aria-pressed="true"]')).toHaveCount(0);
  await page.keyboard.press("?");
  await expect(page.locator("#guidelines")).toBeHidden();

  // Output 1 correct, output 2 incorrect with the second category, output 3 cannot judge.
  await page.keyboard.press("c");
  await page.keyboard.press("i");
  await page.keyboard.press("2");
  await page.keyboard.press("u");
  await expect(page.locator('p.save[data-status="saved"]')).toHaveCount(3);
  await expect(output(page, 1).locator('button[data-label="correct"]')).toHaveAttribute("aria-pressed", "true");
  await expect(output(page, 2).locator('button[data-label="incorrect"]')).toHaveAttribute("aria-pressed", "true");
  await expect(output(page, 2).locator("fieldset.categories input:checked")).toHaveCount(1);
  await expect(output(page, 3).locator('button[data-label="cannot_judge"]')).toHaveAttribute("aria-pressed", "true");
  await expect(page.locator("#progress-text")).toHaveText("1 of 12 items labelled");
  await page.screenshot({ path: "end2end/test-results/item.png", fullPage: true });

  // Undo takes back the last change (output 3), and redoing it saves again.
  await page.keyboard.press("z");
  await expect(output(page, 3).locator('button[data-label="cannot_judge"]')).toHaveAttribute("aria-pressed", "false");
  await expect(page.locator("#progress-text")).toHaveText("0 of 12 items labelled");
  await page.keyboard.press("3");
  await page.keyboard.press("c");
  await expect(page.locator('p.save[data-status="saved"]')).toHaveCount(3);

  // Next item, one label, then a reload mid-item.
  await page.keyboard.press("n");
  await expect(page).toHaveURL(/\/items\/1$/);
  await hydratedItem(page);
  await page.keyboard.press("2");
  await page.keyboard.press("c");
  await expect(output(page, 2).locator("p.save")).toHaveAttribute("data-status", "saved");
  await page.reload();
  await hydratedItem(page);
  await expect(output(page, 2).locator('button[data-label="correct"]')).toHaveAttribute("aria-pressed", "true");
  await expect(output(page, 1).locator('button[data-label="correct"]')).toHaveAttribute("aria-pressed", "false");

  // Back to the first item: everything from before is there.
  await page.keyboard.press("p");
  await expect(page).toHaveURL(/\/items\/0$/);
  await hydratedItem(page);
  await expect(output(page, 2).locator("fieldset.categories input:checked")).toHaveCount(1);
  await expect(output(page, 3).locator('button[data-label="correct"]')).toHaveAttribute("aria-pressed", "true");
  await expect(page.locator("#progress-text")).toHaveText("1 of 12 items labelled");

  // Researcher pages are closed to evaluators.
  await page.goto("/people");
  await expect(page.locator("section.error")).toContainText("may not open this page");
  await page.goto(studyUrl);
  await expect(page.locator("section.error")).toContainText("may not open this page");
  await page.goto("/studies/new");
  await expect(page.locator("section.error")).toContainText("may not open this page");

  expect(bodies.length).toBeGreaterThan(10);
  for (const body of bodies) {
    for (const system of SYSTEMS) {
      expect(body.toLowerCase(), `a response named ${system}`).not.toContain(system);
    }
  }
  await signOut(page);
});

test("the item screen fits 1440×900 without scrolling, and a phone without sideways scrolling", async ({ page }) => {
  await page.setViewportSize({ width: 1440, height: 900 });
  // The second evaluator (sign-ins are throttled per account, and eva signs in often here).
  await signIn(page, "sam");
  await page.goto("/");
  await page.click("#assignments a.continue");
  await hydratedItem(page);
  await page.screenshot({ path: "end2end/test-results/item-1440.png" });
  // Issue 20, 1-2: the last customer turn, all three outputs and every database value are in
  // the viewport, and the page itself does not scroll.
  const inView = async (what: string, locator: ReturnType<Page["locator"]>) => {
    const box = await locator.boundingBox();
    expect(box, what).not.toBeNull();
    expect(box!.y, what).toBeGreaterThanOrEqual(0);
    expect(box!.y + box!.height, what).toBeLessThanOrEqual(900);
    expect(box!.x + box!.width, what).toBeLessThanOrEqual(1440);
  };
  await inView("last customer turn", page.locator("ol.transcript li.customer").last());
  // "how much does this one cost": the project's matcher reads the price as asked.
  await expect(page.locator("table.database tr.asked")).toHaveAttribute("data-attribute", "price");
  for (const d of [1, 2, 3]) await inView(`output ${d}`, output(page, d));
  const cells = page.locator("table.database td");
  await expect(cells).toHaveCount(14 * 3);
  for (let i = 0; i < 14 * 3; i++) await inView(`database cell ${i}`, cells.nth(i));
  expect(await page.evaluate(() => document.scrollingElement!.scrollHeight)).toBeLessThanOrEqual(900);
  // Issue 20, 3: no sideways scrolling on a phone.
  await page.setViewportSize({ width: 390, height: 844 });
  await page.reload();
  await hydratedItem(page);
  await page.screenshot({ path: "end2end/test-results/item-390.png", fullPage: true });
  expect(await page.evaluate(() => document.scrollingElement!.scrollWidth), await wideElements(page)).toBeLessThanOrEqual(390);
  await signOut(page);
});

test("two tabs on one item: the change that loses says so and shows what is stored", async ({ browser }) => {
  const context = await browser.newContext();
  const tabA = await context.newPage();
  await signIn(tabA, "eva");
  const item = `${studyUrl}/items/2`;
  await tabA.goto(item);
  await hydratedItem(tabA);
  // Tab B opens the same item before tab A labels it.
  const tabB = await context.newPage();
  await tabB.goto(item);
  await hydratedItem(tabB);

  // Keyboard only: output 1 correct in tab A, then incorrect in tab B (same revision).
  await tabA.keyboard.press("1");
  await tabA.keyboard.press("c");
  await expect(output(tabA, 1).locator("p.save")).toHaveAttribute("data-status", "saved");
  await tabB.keyboard.press("1");
  await tabB.keyboard.press("i");
  const saveB = output(tabB, 1).locator("p.save");
  await expect(saveB).toHaveAttribute("data-status", "conflict");
  await expect(saveB).toContainText("changed in another tab — now: correct");
  // Tab B adopts the stored label; nothing claims "saved" for the lost change.
  await expect(output(tabB, 1).locator('button[data-label="correct"]')).toHaveAttribute("aria-pressed", "true");
  await expect(output(tabB, 1).locator('button[data-label="incorrect"]')).toHaveAttribute("aria-pressed", "false");

  // An undo in tab A leaves a tombstone: tab B's next change still lands above it.
  const cleared = tabA.waitForResponse((r) => r.url().endsWith("/api/clear_label"));
  await tabA.keyboard.press("z");
  expect((await cleared).status()).toBe(200);
  await expect(output(tabA, 1).locator("p.save")).toHaveAttribute("data-status", "saved");
  await tabB.keyboard.press("Escape"); // "i" had opened the category choice
  await tabB.keyboard.press("1");
  await tabB.keyboard.press("u");
  await expect(saveB).toHaveAttribute("data-status", "conflict");
  await expect(saveB).toContainText("now: unlabelled");
  await tabB.keyboard.press("1");
  await tabB.keyboard.press("u");
  await expect(saveB).toHaveAttribute("data-status", "saved");
  await tabA.reload();
  await hydratedItem(tabA);
  await expect(output(tabA, 1).locator('button[data-label="cannot_judge"]')).toHaveAttribute("aria-pressed", "true");
  await context.close();
});

test("signed out elsewhere: retrying stops, nothing unacknowledged is counted, a new sign-in saves it", async ({ browser }) => {
  const context = await browser.newContext();
  const tab = await context.newPage();
  await signIn(tab, "eva");
  await tab.goto(`${studyUrl}/items/3`);
  await hydratedItem(tab);
  const before = await labelledItems(tab);
  await tab.keyboard.press("1");
  await tab.keyboard.press("c");
  await tab.keyboard.press("2");
  await tab.keyboard.press("c");
  await expect(tab.locator('p.save[data-status="saved"]')).toHaveCount(2);

  // Another tab of the same browser signs out: this tab's session is gone.
  const other = await context.newPage();
  await other.goto("/");
  await signOut(other);
  await tab.keyboard.press("3");
  await tab.keyboard.press("c");
  const third = output(tab, 3).locator("p.save");
  await expect(third).toHaveAttribute("data-status", "signed-out");
  await expect(third).toContainText("not saved: you are signed out");
  // All three outputs look labelled, but the third is not acknowledged: not counted.
  await expect(tab.locator("#progress-text")).toHaveText(`${before} of 12 items labelled`);

  // Signing in again (in the other tab) and asking for a retry saves it, with nothing lost.
  await expect(third.locator("a.sign-in")).toHaveAttribute("href", /\/login\?next=\/studies\/\d+\/items\/3$/);
  await signIn(other, "eva");
  await third.locator("button.retry").click();
  await expect(third).toHaveAttribute("data-status", "saved");
  await expect(tab.locator("#progress-text")).toHaveText(`${before + 1} of 12 items labelled`);
  await tab.reload();
  await hydratedItem(tab);
  await expect(output(tab, 3).locator('button[data-label="correct"]')).toHaveAttribute("aria-pressed", "true");
  await context.close();
});

test("shortcuts work after a click on a category, incorrect needs its category, a typed comment survives a reload", async ({ page }) => {
  await signIn(page, "eva");
  await page.goto(`${studyUrl}/items/5`);
  await hydratedItem(page);
  const before = await labelledItems(page);

  // Issue 20, 5: "i" then Esc stores "incorrect" without a category: shown incomplete, not done.
  await page.keyboard.press("c");
  await page.keyboard.press("c");
  await page.keyboard.press("i");
  await page.keyboard.press("Escape");
  await expect(output(page, 3).locator("p.save")).toHaveAttribute("data-status", "saved");
  await expect(output(page, 3).locator("p.incomplete")).toBeVisible();
  await expect(page.locator("#progress-text")).toHaveText(`${before} of 12 items labelled`);
  // A mouse click on a category radio finishes it, and the shortcuts still work afterwards.
  await output(page, 3).locator("fieldset.categories input[type=radio]").first().click();
  await expect(output(page, 3).locator("p.incomplete")).toBeHidden();
  await expect(page.locator("#progress-text")).toHaveText(`${before + 1} of 12 items labelled`);
  await page.keyboard.press("1");
  await page.keyboard.press("u");
  await expect(output(page, 1).locator('button[data-label="cannot_judge"]')).toHaveAttribute("aria-pressed", "true");

  // Issue 20, 6: keyboard focus and the selected output are one.
  await page.keyboard.press("2");
  await expect(output(page, 2)).toHaveAttribute("aria-current", "true");
  await expect.poll(() => page.evaluate(() => document.activeElement?.id)).toBe("output-2");
  await output(page, 3).locator('button[data-label="correct"]').focus();
  await expect(output(page, 3)).toHaveAttribute("aria-current", "true");
  await expect(output(page, 2)).not.toHaveAttribute("aria-current", "true");

  // Issue 20, 4: a comment typed and never left is saved as typing pauses; a reload keeps it.
  await output(page, 2).locator("textarea").click();
  const saved = page.waitForResponse((r) => r.url().includes("/api/save_label") && r.ok());
  await page.keyboard.type("said the price twice");
  await saved;
  await expect(output(page, 2).locator("p.save")).toHaveAttribute("data-status", "saved");
  await page.evaluate(() => ((window as unknown as { beforeReload: boolean }).beforeReload = true));
  await page.reload();
  await hydratedItem(page);
  expect(await page.evaluate(() => (window as unknown as { beforeReload?: boolean }).beforeReload)).toBeUndefined();
  await expect(output(page, 2).locator("textarea")).toHaveValue("said the price twice");

  // Issue 20, 13: a save that cannot reach the server says so in one sentence and is retried.
  await page.context().setOffline(true);
  await page.keyboard.press("Escape");
  await page.keyboard.press("3");
  await page.keyboard.press("u");
  await expect(output(page, 3).locator("p.save")).toHaveText(/^Not saved — no connection to the workbench; retrying in \d+ s$/);
  await page.context().setOffline(false);
  await expect(output(page, 3).locator("p.save")).toHaveAttribute("data-status", "saved", { timeout: 10000 });

  // Leaving while a comment is still being typed asks first.
  await output(page, 1).locator("textarea").click();
  await page.keyboard.type("x");
  const dialog = page.waitForEvent("dialog");
  await page.close({ runBeforeUnload: true });
  const asked = await dialog;
  expect(asked.type()).toBe("beforeunload");
  await asked.accept();
});

test("a second evaluator sees only the overlap subset", async ({ page }) => {
  const bodies = recordResponses(page);
  await signIn(page, "sam");
  await expect(page.locator("#assignments")).toContainText("0 of 3 items labelled");
  await page.click("#assignments a.continue");
  await hydratedItem(page);
  await expect(page.locator(".item-nav")).toContainText("item 1 of 3");
  // The primary evaluator's labels are not shown to anyone else.
  await expect(page.locator('button[aria-pressed="true"]')).toHaveCount(0);
  const overlap: string[] = [];
  await expect(page.locator("#queue-finished")).toBeHidden();
  for (let i = 0; i < 3; i++) {
    overlap.push(new URL(page.url()).pathname);
    // Sam labels his whole queue: all three outputs correct.
    for (const key of ["c", "c", "c"]) await page.keyboard.press(key);
    await expect(page.locator('p.save[data-status="saved"]')).toHaveCount(3);
    if (i < 2) {
      await page.keyboard.press("n");
      await expect(page.locator(".item-nav")).toContainText(`item ${i + 2} of 3`);
      await hydratedItem(page);
    }
  }
  overlapPaths = overlap;
  // Issue 20, 12: the last label of the queue shows the summary and the way back.
  await expect(page.locator("#queue-finished")).toBeVisible();
  await expect(page.locator("#queue-finished")).toContainText("Queue finished: all 3 items labelled");
  // An item outside the overlap subset does not exist for a second evaluator.
  const base = overlap[0].replace(/\d+$/, "");
  for (let position = 0; position < 12; position++) {
    if (!overlap.includes(`${base}${position}`)) {
      const response = await page.goto(`${base}${position}`);
      expect(response?.status()).toBe(404);
      break;
    }
  }
  for (const body of bodies) {
    for (const system of SYSTEMS) {
      expect(body.toLowerCase(), `a response named ${system}`).not.toContain(system);
    }
  }
});

test("a researcher reads the results, which match the CLI on the exported labels", async ({ page }) => {
  await signIn(page, "rhea");
  await page.goto(`${studyUrl}/results`);
  await expect(page.locator("#table4 tbody tr")).toHaveCount(9);
  await expect(page.locator("svg.chart.bars")).toHaveCount(2);
  await page.screenshot({ path: "end2end/test-results/results.png", fullPage: true });

  const download = page.waitForEvent("download");
  await page.click('a[href$="/export/labels.csv"]');
  const file = await (await download).path();
  const bin = process.env.SHOPKEEPER_BIN ?? "target/debug/shopkeeper";
  const cli = JSON.parse(execFileSync(bin, ["stats", "--labels", file, "--json"], { encoding: "utf-8" }));
  expect(cli.primary_evaluator).toBe("eva");
  for (const row of cli.rates) {
    const cells = page.locator(`#table4 tr[data-system="${row.system}"][data-subset="${row.subset}"]`);
    await expect(cells.locator("td.correct")).toHaveText(String(row.correct));
    await expect(cells.locator("td.judged")).toHaveText(String(row.judged));
  }
  // Evaluators are refused the results page and its exports.
  await signOut(page);
  await signIn(page, "eva");
  await page.goto(`${studyUrl}/results`);
  await expect(page.locator("section.error")).toContainText("may not open this page");
  const refused = await page.request.get(`${studyUrl}/export/labels.csv`);
  expect(refused.status()).toBe(403);
});

test("the results follow new labels without a reload, and switching evaluator stays in the page", async ({ page, browser }) => {
  await signIn(page, "rhea");
  await page.goto(`${studyUrl}/results`);
  await expect(page.locator("#table4 tbody tr")).toHaveCount(9);
  const counts = page.locator("#evaluator-form span.muted");
  const before = await counts.textContent();
  await page.evaluate(() => { (window as unknown as { marker: number }).marker = 1; });

  // The primary evaluator labels one more output elsewhere.
  const context = await browser.newContext();
  const eva = await context.newPage();
  await signIn(eva, "eva");
  await eva.goto(`${studyUrl}/items/9`);
  await hydratedItem(eva);
  await eva.keyboard.press("1");
  await eva.keyboard.press("u");
  await expect(output(eva, 1).locator("p.save")).toHaveAttribute("data-status", "saved");
  await context.close();

  await expect(counts).not.toHaveText(before!, { timeout: 20_000 });
  await expect(page.locator("#live")).toContainText("checked");
  // Switching evaluator: the page's own navigation, not a reload.
  const current = await page.locator("#evaluator").inputValue();
  const other = (await page.locator("#evaluator option").allTextContents()).find((e) => e !== current)!;
  await page.selectOption("#evaluator", other);
  await expect(page).toHaveURL(new RegExp(`evaluator=${other}`));
  await expect(page.locator("#coverage")).toContainText(other);
  expect(await page.evaluate(() => (window as unknown as { marker?: number }).marker)).toBe(1);
});

test("a researcher adjudicates a disagreement, which the results then offer as an evaluator", async ({ page }) => {
  expect(overlapPaths.length).toBeGreaterThan(0);
  const item = overlapPaths[0];
  // Sam changes his label of one output to "cannot judge"; Eva calls all three correct.
  await signIn(page, "sam");
  await page.goto(item);
  await hydratedItem(page);
  for (const key of ["1", "u"]) await page.keyboard.press(key);
  await expect(page.locator('p.save[data-status="saved"]')).toHaveCount(1);
  await signOut(page);
  await signIn(page, "eva");
  await page.goto(item);
  await hydratedItem(page);
  for (const key of ["1", "c", "2", "c", "3", "c"]) await page.keyboard.press(key);
  // (Outputs she had called correct before need no save.)
  await expect(page.locator('button[data-label="correct"][aria-pressed="true"]')).toHaveCount(3);
  await expect(page.locator('p.save[data-status="saved"]')).toHaveCount(await page.locator('p.save:not([data-status="idle"])').count());
  await expect(page.locator('p.save[data-status="saving"]')).toHaveCount(0);
  await signOut(page);

  await signIn(page, "rhea");
  await page.goto(`${studyUrl}/results`);
  const disagreement = page.locator("#disagreements li", { hasText: "sam: cannot judge" }).first();
  await disagreement.locator("a").click();
  await expect(page).toHaveURL(/\/adjudicate\/\d+$/);
  await expect(page.locator("article.unit")).toHaveCount(3);
  const samSaysCannotJudge = page.locator('li[data-evaluator="sam"]', { hasText: "cannot judge" });
  const unit = page.locator("article.unit").filter({ has: samSaysCannotJudge });
  await expect(unit).toHaveCount(1);
  await expect(unit.locator('li[data-evaluator="eva"]')).toContainText("correct");
  await expect(unit.locator('li[data-evaluator="sam"]')).toContainText("cannot judge");
  const system = await unit.getAttribute("data-system");
  expect(SYSTEMS).toContain(system);
  await page.screenshot({ path: "end2end/test-results/adjudicate.png", fullPage: true });
  await unit.locator('input[name=label][value=correct]').check();
  await unit.locator("button[type=submit]").click();
  await expect(unit.locator("p.decided")).toHaveText("Adjudicated: correct");
  // On a phone the view stacks without sideways scrolling.
  await page.setViewportSize({ width: 390, height: 844 });
  expect(await page.evaluate(() => document.documentElement.scrollWidth)).toBeLessThanOrEqual(390);
  await page.setViewportSize({ width: 1280, height: 720 });
  // The results show the decision and offer "adjudicated" as an evaluator; the agreement
  // stays between the two evaluators.
  await page.goto(`${studyUrl}/results`);
  await expect(page.locator("#disagreements")).toContainText("adjudicated: correct");
  await expect(page.locator("#agreement")).not.toContainText("adjudicated");
  await expect(page.locator('select[name=evaluator] option[value="adjudicated"]')).toHaveCount(1);
});

test("an evaluator flags an item with the keyboard and the researcher finds it on the study page", async ({ page }) => {
  // (Sam: Eva has signed in so often that the sign-in throttle would make her wait.)
  const item = overlapPaths[0];
  await signIn(page, "sam");
  await page.goto(item);
  await hydratedItem(page);
  await page.keyboard.press("f");
  await expect(page.locator("#flag-note")).toBeFocused();
  await page.keyboard.type("the price in the database looks wrong");
  await page.keyboard.press("Enter");
  await expect(page.locator("#flag .flag-status")).toHaveText("flagged for the researcher");
  // Keys work again at once, and the flag survives a reload.
  await page.keyboard.press("n");
  await expect(page).not.toHaveURL(new RegExp(`${item}$`));
  await page.goto(item);
  await expect(page.locator("#flag")).toHaveAttribute("data-flagged", "true");
  // Issue 20, 8: `l` opens the item list with each item's state; it filters by state.
  await hydratedItem(page);
  await page.keyboard.press("l");
  await expect(page).toHaveURL(/\/queue$/);
  await expect(page.locator("#queue-items li")).toHaveCount(3);
  await page.setViewportSize({ width: 390, height: 844 });
  expect(await page.evaluate(() => document.documentElement.scrollWidth)).toBeLessThanOrEqual(390);
  await page.setViewportSize({ width: 1280, height: 720 });
  await page.click('a[data-filter="flagged"]');
  await expect(page.locator("#queue-items li")).toHaveCount(1);
  await expect(page.locator("#queue-items li")).toContainText("flagged");
  await page.click("#queue-items li a");
  await expect(page).toHaveURL(new RegExp(`${item}$`));
  await signOut(page);
  await signIn(page, "rhea");
  await page.goto("/");
  await expect(page.locator("#studies")).toContainText("eva (primary)");
  await page.screenshot({ path: "end2end/test-results/home.png", fullPage: true });
  await page.goto(studyUrl);
  await expect(page.locator("#flags tbody tr")).toHaveCount(1);
  await expect(page.locator("#flags")).toContainText("the price in the database looks wrong");
  await page.screenshot({ path: "end2end/test-results/study.png", fullPage: true });
  await page.click("#flags a");
  await expect(page.locator("#item-flags")).toContainText("Flagged by sam");
});

test("a labels every output not yet labelled correct, and z takes them back one by one", async ({ page }) => {
  await signIn(page, "eva");
  await page.goto(`${studyUrl}/items/11`);
  await hydratedItem(page);
  const correct = page.locator('button[data-label="correct"][aria-pressed="true"]');
  const before = await correct.count();
  const unlabelled = 3 - (await page.locator('button[aria-pressed="true"]').count());
  expect(unlabelled, "the last item is still open here").toBeGreaterThan(0);
  await page.keyboard.press("a");
  await expect(correct).toHaveCount(before + unlabelled);
  await expect(page.locator('button[aria-pressed="true"]')).toHaveCount(3);
  await page.keyboard.press("z");
  await expect(correct).toHaveCount(before + unlabelled - 1);
});
