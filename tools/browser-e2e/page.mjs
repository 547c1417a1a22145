// What the browser tests of `mklandmarks serve` share: the server, Debian's
// headless Chromium, and finding points on the page's map.
import { chromium } from "playwright-core";
import { spawn } from "node:child_process";

export function check(ok, what) {
  if (!ok) throw new Error(`check failed: ${what}`);
}

// `mklandmarks serve SCENE` on a free port; resolves to the process and its URL.
export async function startServer(bin, scene) {
  const server = spawn(bin, ["serve", scene, "--port", "0"], { stdio: ["ignore", "pipe", "inherit"] });
  const url = await new Promise((resolve, reject) => {
    let out = "";
    server.stdout.on("data", (d) => {
      out += d;
      const m = out.match(/http:\/\/127\.0\.0\.1:\d+\//);
      if (m) resolve(m[0]);
    });
    server.on("error", (e) => reject(new Error(`cannot start ${bin}: ${e.message}`)));
    server.on("exit", (code) => reject(new Error(`mklandmarks serve exited with ${code}`)));
    setTimeout(() => reject(new Error("mklandmarks serve printed no address in 60 s")), 60000);
  });
  return { server, url };
}

export function launchBrowser() {
  return chromium.launch({
    executablePath: process.env.CHROMIUM || "/usr/bin/chromium",
    args: [
      "--no-sandbox",
      "--disable-gpu",
      "--disable-quic",
      "--no-first-run",
      "--disable-background-networking",
      "--disable-component-update",
      "--disable-sync",
    ],
  });
}

// A page on `url` that records page errors, console errors and requests
// leaving the server in `problems`.
export async function openPage(browser, url) {
  const page = await browser.newPage({ viewport: { width: 1400, height: 900 } });
  const problems = [];
  page.on("pageerror", (e) => problems.push(`page error: ${e.message}`));
  page.on("console", (m) => m.type() === "error" && problems.push(`console error: ${m.text()}`));
  page.on("request", (r) => !r.url().startsWith(url) && problems.push(`request outside the server: ${r.url()}`));
  await page.goto(url);
  return { page, problems };
}

// Waits until the page lists `n` unsaved edits.
export function pending(page, n) {
  return page.waitForFunction((n) => document.querySelectorAll("#pending li").length === n, n, { timeout: 10000 });
}

// A screen point inside `room` that the page's hit testing gives to its
// outline (not a centre marker, label or object); with `clear` > 0, one
// whose map cell and the cells `clear` around it are navigable floor in the
// level's map image (decoded here, in the browser), placed on that cell's
// centre. Returns {screen: [x, y], map: [u, v], cellPixels} or null.
export function pointIn(page, room, clear = 0) {
  return page.evaluate(
    async ([room, clear]) => {
      const svg = document.getElementById("map");
      const ctm = svg.getScreenCTM();
      let navigable = null;
      if (clear > 0) {
        const img = new Image();
        img.src = document.getElementById("map-image").getAttribute("href");
        await img.decode();
        const canvas = document.createElement("canvas");
        [canvas.width, canvas.height] = [img.width, img.height];
        const ctx = canvas.getContext("2d");
        ctx.drawImage(img, 0, 0);
        const px = ctx.getImageData(0, 0, img.width, img.height).data;
        navigable = (x, y) =>
          x >= 0 && y >= 0 && x < img.width && y < img.height && px[4 * (y * img.width + x)] === 196;
      }
      const poly = document.getElementById(`room-${room}`);
      const pts = [...poly.points];
      const cx = pts.reduce((s, p) => s + p.x, 0) / pts.length;
      const cy = pts.reduce((s, p) => s + p.y, 0) / pts.length;
      for (const f of [0.3, 0.5, 0.15, 0.7, 0.05, 0.85]) {
        for (const p of pts) {
          let u = cx + (p.x - cx) * f;
          let v = cy + (p.y - cy) * f;
          if (clear > 0) {
            const [i, j] = [Math.floor(u), Math.floor(v)];
            let open = true;
            for (let dy = -clear; dy <= clear; dy++) for (let dx = -clear; dx <= clear; dx++) open &&= navigable(i + dx, j + dy);
            if (!open) continue;
            [u, v] = [i + 0.5, j + 0.5];
          }
          const x = ctm.a * u + ctm.c * v + ctm.e;
          const y = ctm.b * u + ctm.d * v + ctm.f;
          if (document.elementFromPoint(x, y)?.id === `room-${room}`) return { screen: [x, y], map: [u, v], cellPixels: ctm.a };
        }
      }
      return null;
    },
    [room, clear]
  );
}

// A screen point that the page's hit testing gives to element `id` (an
// object box): its centre, else points towards its corners.
export function pointOn(page, id) {
  return page.evaluate((id) => {
    const el = document.getElementById(id);
    const box = el.getBoundingClientRect();
    const [cx, cy] = [box.x + box.width / 2, box.y + box.height / 2];
    for (const f of [0, 0.25, 0.4]) {
      for (const [sx, sy] of [[1, 1], [-1, 1], [1, -1], [-1, -1]]) {
        const [x, y] = [cx + sx * f * box.width, cy + sy * f * box.height];
        if (document.elementFromPoint(x, y)?.id === id) return [x, y];
      }
    }
    return null;
  }, id);
}

// Drags the mouse from `from` to `to` (screen points) in small steps.
export async function drag(page, from, to) {
  await page.mouse.move(from[0], from[1]);
  await page.mouse.down();
  await page.mouse.move(to[0], to[1], { steps: 12 });
  await page.mouse.up();
}

// Starts the server on `scene` and the browser, runs `body(browser, url)`,
// then closes both; on a failed check prints `name: message` and exits 1.
export async function runTest(name, bin, scene, body) {
  const { server, url } = await startServer(bin, scene);
  const browser = await launchBrowser();
  let failed = null;
  try {
    await body(browser, url);
  } catch (e) {
    failed = e;
  } finally {
    await browser.close();
    server.kill();
  }
  if (failed) {
    console.error(`${name}: ${failed.message}`);
    process.exit(1);
  }
}
