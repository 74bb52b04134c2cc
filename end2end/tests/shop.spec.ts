// The live shop (issue 22): play the customer (enter, walk to camera 1, greet, ask the price), change the price in the table,
// ask again and see the proposed shopkeeper say the new price while the baseline does not
// change; the replay marks what the edit changed; the exported transcript is a study that
// `shopkeeper import` accepts. scripts/e2e.sh serves small models trained for this run.
import { test, expect, Page } from "@playwright/test";
import { execFileSync } from "node:child_process";
import { mkdtempSync, readFileSync, rmSync } from "node:fs";
import { tmpdir } from "node:os";
import { join } from "node:path";
import { signIn } from "./support";

async function send(page: Page, turns: number) {
  await page.click("#shop-send");
  await expect(page.locator("#shop-transcript > li")).toHaveCount(turns);
  await expect(page.locator("#shop-send")).toHaveText("Send");
}

async function ask(page: Page, turns: number) {
  await page.selectOption("#shop-action", "C_QUESTION_ABOUT_FEATURE");
  await page.selectOption("#shop-topic", "price");
  await page.fill("#shop-said", "how much does this camera cost");
  await send(page, turns);
}

/** Opens the shop at a viewport and plays the first four turns: enter, walk to camera 1,
 *  greet, ask the price. */
async function openAndAskPrice(page: Page, width: number, height: number) {
  await page.setViewportSize({ width, height });
  await signIn(page, "rhea");
  await page.goto("/shop");
  await expect(page.locator("#shop-send")).toBeEnabled();

  await page.selectOption("#shop-action", "C_ENTERS");
  await send(page, 1);
  await page.selectOption("#shop-action", "C_WALKS_TO_CAMERA");
  await page.selectOption("#shop-walk", "CAMERA_1");
  await send(page, 2);
  await page.selectOption("#shop-action", "C_GREETS");
  await page.fill("#shop-said", "hello");
  await send(page, 3);
  await ask(page, 4);
}

test("the live shop: the proposed answer follows an edited price, the baseline's does not", async ({ page }) => {
  await openAndAskPrice(page, 1440, 900);

  const proposed = page.locator("#answer-proposed .utterance");
  const baseline = page.locator("#answer-baseline .utterance");
  const said = (await proposed.textContent()) ?? "";
  // The camera whose price the proposed system spoke of (it addresses camera 1 here).
  let camera = -1;
  for (let c = 0; c < 3; c++) {
    const price = await page.locator(`input[data-camera="${c}"][data-attribute="price"]`).inputValue();
    if (price && said.includes(price)) camera = c;
  }
  expect(camera, `the proposed answer names a price: ${said}`).toBeGreaterThanOrEqual(0);
  const before = await baseline.textContent();

  const cell = page.locator(`input[data-camera="${camera}"][data-attribute="price"]`);
  await cell.fill("$9,876");
  await cell.press("Tab");
  await expect(page.locator("#shop-db-id")).toContainText("-edit-1");
  await ask(page, 5);
  await expect(proposed).toContainText("$9,876");
  // The baseline answers the second question too (its history differs), never with the new
  // price: it has no way to read the table. The replay below holds the history fixed.
  await expect(baseline).not.toContainText("$9,876");
  expect(before).not.toContain("$9,876");
  await page.screenshot({ path: "end2end/test-results/shop-1440.png", fullPage: true });

  // The replay against the edited database: turn 4's proposed answer changed, no baseline row.
  await page.click("#shop-replay");
  const replay = page.locator("#shop-replay-result");
  await expect(replay).toBeVisible();
  await expect(replay.locator('tr.changed[data-system="proposed"]').first()).toBeVisible();
  await expect(replay.locator('tr.changed[data-system="baseline"]')).toHaveCount(0);

  // Another camera swapped in from the catalogue: its name in the table, camera 3's place kept.
  const swap = page.locator("select.swap").nth(2);
  const other = await swap.locator("option").nth(5).getAttribute("value");
  await swap.selectOption(other!);
  await expect(page.locator('input[data-camera="2"][data-attribute="camera_name"]')).toHaveValue(other!);
  await expect(page.locator('input[data-camera="2"][data-attribute="camera_ID"]')).toHaveValue("CAMERA_3");
  await expect(page.locator("#shop-db-id")).toContainText("-edit-2");

  // The JSON transcript is a study `shopkeeper import` accepts.
  const download = page.waitForEvent("download");
  await page.click("#shop-json");
  const file = await (await download).path();
  const dir = mkdtempSync(join(tmpdir(), "shop-import-"));
  const out = execFileSync(process.env.SHOPKEEPER_BIN ?? "target/debug/shopkeeper", [
    "import", "--database", `sqlite://${dir}/import.db`, "--format", "json",
    "--predictions", file!, "--study", "from the live shop",
  ]).toString();
  expect(out).toContain("5 items");
  expect(JSON.parse(readFileSync(file!, "utf8")).items).toHaveLength(5);
  rmSync(dir, { recursive: true, force: true });

  // The phone: everything reachable without sideways scrolling of the page.
  await page.setViewportSize({ width: 390, height: 844 });
  await page.screenshot({ path: "end2end/test-results/shop-390.png", fullPage: true });
  const wide = await page.evaluate(() => document.documentElement.scrollWidth);
  expect(wide).toBeLessThanOrEqual(390);
});

test("the live shop's transcript keeps the newest turn in view", async ({ page }) => {
  // On a phone four turns already overflow the transcript's own scrolling box.
  await openAndAskPrice(page, 390, 844);
  await ask(page, 5);
  const box = page.locator("#shop-transcript");
  const overflow = await box.evaluate((el) => el.scrollHeight - el.clientHeight);
  expect(overflow, "five turns overflow the transcript's box").toBeGreaterThan(0);
  await expect
    .poll(() => box.evaluate((el) => el.scrollHeight - el.clientHeight - el.scrollTop))
    .toBeLessThanOrEqual(1);
});
