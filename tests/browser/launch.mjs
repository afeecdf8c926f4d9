// Launches Debian's chromium (or HEMIBAKE_CHROMIUM) as the browser tests need it: WebGL
// without a GPU, and no network of its own. Shared by page.mjs and lightmap.mjs.

import { chromium } from "playwright-core";

export function launch() {
  return chromium.launch({
    executablePath: process.env.HEMIBAKE_CHROMIUM || "/usr/bin/chromium",
    args: [
      "--no-sandbox",
      // WebGL without a GPU: SwiftShader, which recent Chromium only allows when asked.
      "--use-angle=swiftshader",
      "--enable-unsafe-swiftshader",
      "--ignore-gpu-blocklist",
      // This machine's network is closed: no background connections, no lookups.
      "--disable-background-networking",
      "--disable-component-update",
      "--disable-sync",
      "--no-first-run",
      "--disable-quic",
    ],
  });
}
