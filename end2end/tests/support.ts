// What every browser test shares: the evaluators' password, signing in through the form, and
// an output card by its on-screen number. (Not a spec file: Playwright runs only *.spec.ts.)
import { expect, Page } from "@playwright/test";

export const PASSWORD = "labeling-pass-1";

export async function signIn(page: Page, name: string, password = PASSWORD) {
  await page.goto("/login");
  await page.fill("#login-form input[name=name]", name);
  await page.fill("#login-form input[name=password]", password);
  await page.click("#login-form button[type=submit]");
  await expect(page.locator("#who-am-i")).toContainText(name);
}

export function output(page: Page, display: number) {
  return page.locator(`article.output[data-display="${display}"]`);
}
