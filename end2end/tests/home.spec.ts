// The home page hydrates and its status panel makes a real server-function
// round trip to SQLite.
import { test, expect } from "@playwright/test";

test("home page hydrates and refreshes its status from the server", async ({ page }) => {
  await page.goto("/");
  // Server-rendered content is there before any script runs.
  await expect(page.locator("h1")).toHaveText("Workbench status");
  await expect(page.locator("#schema-version")).not.toBeEmpty();

  // Hydration: an effect (browser-only) flips this attribute.
  await expect(page.locator("section.status")).toHaveAttribute("data-hydrated", "true");
  const before = await page.locator("#checked-at").textContent();

  const response = page.waitForResponse(
    (r) => r.url().endsWith("/api/status") && r.request().method() === "POST",
  );
  await page.locator("#refresh-status").click();
  const body = await (await response).json();
  expect(body.schema_version).toBeGreaterThan(0);
  expect(body.tables.map((t: { table: string }) => t.table)).toContain("labels");

  await expect(page.locator("#refresh-count")).toHaveText("refreshed 1 times");
  await expect(page.locator("#checked-at")).toHaveText(body.checked_at);
  expect(body.checked_at).not.toBe(before);
  await expect(page.locator('tr[data-table="studies"] td.num')).toHaveText(/^\d+$/);
});
