// The researcher's whole path in one run (issue 21, "done when"): import a study, create two
// evaluators (the form confirms and empties), assign them, let them label (scripted through
// the same server functions the item screen calls), open the results, adjudicate two
// disagreements, switch evaluators, export every file, copy the LaTeX Table 4 — and every
// number of Table 4 equals `shopkeeper stats --labels` on the exported CSV, for the primary
// evaluator and for the adjudicated labels. Then a deactivated evaluator is kept out.
// Runs after labeling.spec.ts, whose first test created the researcher "rhea".
import { test, expect, Page, APIRequestContext, Browser } from "@playwright/test";
import { PASSWORD, signIn } from "./support";
import path from "path";
import fs from "fs";
import os from "os";
import { execFileSync } from "child_process";

const STUDY_FILE = path.join(__dirname, "../../fixtures/studies/e2e.json");

test.describe.configure({ mode: "serial" });

let studyUrl = "";
let studyId = 0;

/** Signs `name` in through the API in a fresh context; returns its request context and token. */
async function apiSession(browser: Browser, name: string): Promise<[APIRequestContext, string, () => Promise<void>]> {
  const context = await browser.newContext();
  const request = context.request;
  const login = await request.post("/api/login", { form: { name, password: PASSWORD }, maxRedirects: 0 });
  expect(login.status(), await login.text()).toBeLessThan(400);
  const me = await (await request.post("/api/me")).json();
  return [request, me.csrf as string, () => context.close()];
}

async function label(request: APIRequestContext, csrf: string, position: number, display: number, verdict: string, category?: string) {
  const form: Record<string, string> = {
    csrf, study: String(studyId), position: String(position), display: String(display),
    client_id: `path-${csrf.slice(0, 6)}-${position}-${display}-${verdict}`, revision: "1",
    label: verdict, comment: "", duration_ms: "2500",
  };
  if (category) form.category = category;
  return request.post("/api/save_label", { form, headers: { accept: "application/json" } });
}

/** Table 4 on the page equals the CLI's rates on the exported labels, for `evaluator`. */
async function table4MatchesCli(page: Page, file: string, evaluator: string) {
  const bin = process.env.SHOPKEEPER_BIN ?? "target/debug/shopkeeper";
  const cli = JSON.parse(execFileSync(bin, ["stats", "--labels", file, "--evaluator", evaluator, "--json"], { encoding: "utf-8" }));
  expect(cli.rates.length).toBeGreaterThan(0);
  for (const row of cli.rates) {
    const cells = page.locator(`#table4 tr[data-system="${row.system}"][data-subset="${row.subset}"]`);
    await expect(cells.locator("td.correct"), `${evaluator} ${row.system} ${row.subset}`).toHaveText(String(row.correct));
    await expect(cells.locator("td.judged"), `${evaluator} ${row.system} ${row.subset}`).toHaveText(String(row.judged));
  }
}

test("the researcher's whole path: import, people, assignment, labels, results, adjudication, exports", async ({ page, browser }) => {
  test.setTimeout(240_000);
  await page.setViewportSize({ width: 1440, height: 900 });
  await signIn(page, "rhea");
  await page.goto("/studies/new");
  await page.fill("#upload-form input[name=name]", "paper path");
  await page.fill("#upload-form input[name=overlap]", "0.25");
  await page.setInputFiles("#upload-form input[name=files]", STUDY_FILE);
  await page.click("#upload-form button[type=submit]");
  await expect(page).toHaveURL(/\/studies\/\d+$/);
  studyUrl = new URL(page.url()).pathname;
  studyId = Number(studyUrl.split("/").pop());

  await page.goto("/people");
  for (const name of ["ana", "ben"]) {
    await page.fill("#new-account input[name=name]", name);
    await page.fill("#new-account input[name=password]", PASSWORD);
    await page.click("#new-account button[type=submit]");
    await expect(page.locator("#account-created")).toHaveText(`Created evaluator ${name}. Hand the password over in person; they can sign in now.`);
    await expect(page.locator("#new-account input[name=name]")).toHaveValue("");
  }
  await page.goto(studyUrl);
  for (const [name, role] of [["ana", "primary"], ["ben", "second"]]) {
    await page.selectOption("#assign-form select[name=evaluator]", name);
    await page.selectOption("#assign-form select[name=role]", role);
    await page.click("#assign-form button[type=submit]");
    await expect(page.locator(`#assignees tr[data-evaluator="${name}"]`)).toBeVisible();
  }
  // Renamed before anyone labels; the categories stay the paper's.
  await page.fill("#rename-form input[name=name]", "paper path (pilot)");
  await page.click("#rename-form button[type=submit]");
  await expect(page.locator("h1")).toHaveText("paper path (pilot)");

  // Scripted labeling: ana every item (output 2 of even items incorrect), ben the overlap
  // subset (cannot judge output 1, incorrect output 3) — disagreements on every overlap item.
  const [ana, anaCsrf, closeAna] = await apiSession(browser, "ana");
  const first = await (await ana.post("/api/item", { form: { study: String(studyId), position: "0" } })).json();
  const category = first.categories[0] as string;
  for (let position = 0; position < 12; position++) {
    for (const display of [1, 2, 3]) {
      const wrong = display === 2 && position % 2 === 0;
      const answer = await label(ana, anaCsrf, position, display, wrong ? "incorrect" : "correct", wrong ? category : undefined);
      expect(answer.status(), await answer.text()).toBe(200);
    }
  }
  await closeAna();
  const [ben, benCsrf, closeBen] = await apiSession(browser, "ben");
  let overlap = 0;
  for (let position = 0; position < 12; position++) {
    const answer = await label(ben, benCsrf, position, 1, "cannot_judge");
    if (answer.status() === 404) continue;
    expect(answer.status(), await answer.text()).toBe(200);
    overlap++;
    expect((await label(ben, benCsrf, position, 2, "correct")).status()).toBe(200);
    expect((await label(ben, benCsrf, position, 3, "incorrect", category)).status()).toBe(200);
  }
  expect(overlap).toBe(3);
  await closeBen();

  await page.goto(`${studyUrl}/results`);
  await expect(page.locator("#coverage")).toHaveText("primary evaluator ana: 12 of 12 items");
  await page.locator("#disagreements").evaluate((d) => ((d.closest("details") as HTMLDetailsElement).open = true));
  await expect(page.locator("#disagreements li").first()).toBeVisible();
  expect(await page.locator("#disagreements li").count()).toBeGreaterThanOrEqual(2);
  await page.screenshot({ path: "end2end/test-results/results-1440.png" });

  // Issue 21, 11: no chart text reaches outside its chart; the three action heatmaps stand
  // side by side, each named by its system; every chart downloads as SVG and as PNG.
  const clipped = await page.evaluate(() => {
    const out: string[] = [];
    for (const svg of Array.from(document.querySelectorAll("svg.chart"))) {
      const box = svg.getBoundingClientRect();
      for (const t of Array.from(svg.querySelectorAll("text"))) {
        const r = t.getBoundingClientRect();
        if (r.width > 0 && (r.left < box.left - 0.5 || r.right > box.right + 0.5 || r.top < box.top - 0.5 || r.bottom > box.bottom + 0.5)) {
          out.push(`${svg.getAttribute("aria-label")}: "${t.textContent}"`);
        }
      }
    }
    return out;
  });
  expect(clipped).toEqual([]);
  const tops = await page.locator(".action-confusion figure").evaluateAll((fs) => fs.map((f) => Math.round(f.getBoundingClientRect().top)));
  expect(tops.length).toBe(3);
  expect(new Set(tops).size, `heatmap tops ${tops}`).toBe(1);
  await expect(page.locator(".action-confusion figcaption strong")).toHaveText(["baseline", "coreqa", "proposed"]);
  await page.locator(".action-confusion").screenshot({ path: "end2end/test-results/heatmaps-1440.png" });
  const svgDownload = page.waitForEvent("download");
  await page.locator('#chart-table4 button[data-download="svg"]').click();
  const svgFile = await (await svgDownload).path();
  expect(fs.readFileSync(svgFile, "utf-8")).toContain("<svg");
  const pngDownload = page.waitForEvent("download");
  await page.locator('#chart-actions-proposed button[data-download="png"]').click();
  const png = await pngDownload;
  expect(png.suggestedFilename()).toBe("actions-proposed.png");
  expect(fs.readFileSync(await png.path()).subarray(1, 4).toString()).toBe("PNG");

  // Two adjudications: the first disagreement, then the next one.
  await page.locator("#disagreements li a").first().click();
  await expect(page).toHaveURL(/\/adjudicate\/\d+$/);
  for (let round = 0; round < 2; round++) {
    // Ben called one output of every overlap item "cannot judge"; Ana never did.
    const open = page.locator("article.unit")
      .filter({ has: page.locator('li[data-evaluator="ben"]', { hasText: "cannot judge" }) })
      .filter({ hasNot: page.locator("p.decided", { hasText: "Adjudicated" }) })
      .first();
    const unit = page.locator(`article.unit[data-system="${await open.getAttribute("data-system")}"]`);
    await unit.locator("input[name=label][value=correct]").check();
    await unit.locator("button[type=submit]").click();
    await expect(unit.locator("p.decided")).toHaveText("Adjudicated: correct");
    if (round === 0) {
      const next = page.locator('a[rel="next"]', { hasText: "Next disagreement" });
      if (await next.count()) await next.click();
      await expect(page.locator("article.unit").first()).toBeVisible();
    }
  }

  // Results again: the adjudicated labels are an evaluator of their own; switch to each.
  await page.goto(`${studyUrl}/results`);
  await expect(page.locator('#evaluator option[value="adjudicated"]')).toHaveCount(1);
  const downloads = fs.mkdtempSync(path.join(os.tmpdir(), "researcher-"));
  const save = async (selector: string, name: string) => {
    const download = page.waitForEvent("download");
    await page.click(selector);
    const file = path.join(downloads, name);
    await (await download).saveAs(file);
    return file;
  };
  const labelsCsv = await save('a[href$="/export/labels.csv"]', "labels.csv");
  const overlapCsv = await save('a[href$="/export/overlap.csv"]', "overlap.csv");
  const statsJson = await save('a[href*="/export/stats.json"]', "stats.json");
  expect(fs.readFileSync(overlapCsv, "utf-8").split("\n")[0]).toContain("ben");
  expect(JSON.parse(fs.readFileSync(statsJson, "utf-8")).primary_evaluator).toBe("ana");
  await table4MatchesCli(page, labelsCsv, "ana");

  await page.selectOption("#evaluator", "adjudicated");
  await expect(page).toHaveURL(/evaluator=adjudicated/);
  await expect(page.locator("#evaluator")).toHaveValue("adjudicated");
  await table4MatchesCli(page, labelsCsv, "adjudicated");
  await page.selectOption("#evaluator", "ben");
  await expect(page.locator("#coverage")).toContainText("second evaluator ben: 3 of 3 overlap items");
  await table4MatchesCli(page, labelsCsv, "ben");
  fs.rmSync(downloads, { recursive: true, force: true });

  // "Copy" puts the LaTeX table on the clipboard, the same text the page shows.
  await page.context().grantPermissions(["clipboard-read", "clipboard-write"]);
  await page.locator("#as-text summary").click();
  await page.locator("figure.copy", { has: page.locator("#table4-latex") }).locator("button").click();
  const copied = await page.evaluate(() => navigator.clipboard.readText());
  expect(copied).toContain("\\begin{tabular}");
  expect(copied).toBe(await page.locator("#table4-latex").inputValue());

  // Deactivating ben ends his sign-ins; his labels stay in the results.
  await page.goto("/people");
  await page.locator('tr[data-person="ben"] button', { hasText: "Deactivate" }).click();
  await expect(page.locator('tr[data-person="ben"] .status')).toHaveText("deactivated");
  const bens = await browser.newContext();
  const benPage = await bens.newPage();
  await benPage.goto("/login");
  await benPage.fill("#login-form input[name=name]", "ben");
  await benPage.fill("#login-form input[name=password]", PASSWORD);
  await benPage.click("#login-form button[type=submit]");
  await expect(benPage.locator("p.error")).toContainText("this account is deactivated");
  await bens.close();
  await page.goto(`${studyUrl}/results?evaluator=ben`);
  await expect(page.locator("#coverage")).toContainText("ben");
});
