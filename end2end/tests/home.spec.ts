// The home page hydrates; its status panel (row counts of the database) is for researchers
// only: an anonymous visitor sees none of it, in the page or from `/api/status`. The
// researcher's side of the panel is exercised in labeling.spec.ts once an account exists.
import { test, expect } from "@playwright/test";

test("home page hydrates and shows anonymous visitors no database counts", async ({ page }) => {
  await page.goto("/");
  // Server-rendered content is there before any script runs.
  await expect(page.locator("h1")).toHaveText("Shopkeeper workbench");
  // Hydration: an effect (browser-only) flips this attribute.
  await expect(page.locator("section.status")).toHaveAttribute("data-hydrated", "true");
  await expect(page.locator("#schema-version")).toHaveCount(0);
  await expect(page.locator("table.counts")).toHaveCount(0);

  const answer = await page.request.post("/api/status", {
    headers: { "content-type": "application/x-www-form-urlencoded" },
  });
  expect(answer.status()).toBe(200);
  expect(await answer.json()).toBeNull();
});
