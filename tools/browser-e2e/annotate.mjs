// End-to-end test of `mklandmarks serve` in Debian's headless Chromium:
// select a room by clicking it on the map, change its type, drag another
// room's centre, add a room, delete one and undo that, save; then check
// landmarks.json on disk, and that a rerun of `mklandmarks auto` keeps the
// edits.
//
//   node annotate.mjs MKLANDMARKS SCENE_DIR [SCREENSHOT.png]
//
// Exits non-zero with a message on the first failed check.
import { chromium } from "playwright-core";
import { spawn, execFileSync } from "node:child_process";
import fs from "node:fs";
import path from "node:path";

const [bin, scene, screenshot] = process.argv.slice(2);
if (!bin || !scene) {
  console.error("usage: node annotate.mjs MKLANDMARKS SCENE_DIR [SCREENSHOT.png]");
  process.exit(2);
}
const file = path.join(scene, "landmarks.json");
const read = () => JSON.parse(fs.readFileSync(file, "utf8"));
function check(ok, what) {
  if (!ok) throw new Error(`check failed: ${what}`);
}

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

const browser = await chromium.launch({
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
let failed = null;
try {
  const page = await browser.newPage({ viewport: { width: 1400, height: 900 } });
  const problems = [];
  page.on("pageerror", (e) => problems.push(`page error: ${e.message}`));
  page.on("console", (m) => m.type() === "error" && problems.push(`console error: ${m.text()}`));
  page.on("request", (r) => !r.url().startsWith(url) && problems.push(`request outside the server: ${r.url()}`));

  const before = read();
  const onLevel0 = before.rooms.filter((r) => r.level === 0 && r.polygon.length >= 3);
  check(onLevel0.length >= 3, `at least 3 rooms with outlines on level 0 (have ${onLevel0.length})`);
  const [a, b, c] = onLevel0;
  await page.goto(url);
  await page.waitForSelector(`#centre-${a.id}`);
  const pending = async (n) => {
    await page.waitForFunction((n) => document.querySelectorAll("#pending li").length === n, n, { timeout: 10000 });
  };

  // A screen point inside `room` that the page's hit testing gives to its
  // outline (not a centre marker, label or object); with `open`, one whose
  // map cell and the cells 3 around it are navigable floor in the level's
  // map image (decoded here, in the browser), placed on that cell's centre.
  const pointIn = (room, open) =>
    page.evaluate(
      async ([room, open]) => {
        const svg = document.getElementById("map");
        const ctm = svg.getScreenCTM();
        let navigable = null;
        if (open) {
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
        for (const f of [0.3, 0.5, 0.15, 0.7]) {
          for (const p of pts) {
            let u = cx + (p.x - cx) * f;
            let v = cy + (p.y - cy) * f;
            if (open) {
              const [i, j] = [Math.floor(u), Math.floor(v)];
              let clear = true;
              for (let dy = -3; dy <= 3; dy++) for (let dx = -3; dx <= 3; dx++) clear &&= navigable(i + dx, j + dy);
              if (!clear) continue;
              [u, v] = [i + 0.5, j + 0.5];
            }
            const x = ctm.a * u + ctm.c * v + ctm.e;
            const y = ctm.b * u + ctm.d * v + ctm.f;
            if (document.elementFromPoint(x, y)?.id === `room-${room}`) return { screen: [x, y], map: [u, v] };
          }
        }
        return null;
      },
      [room, !!open]
    );

  // 1. Click room a on the map: it is selected, its type shown.
  const pa = (await pointIn(a.id))?.screen;
  check(pa !== undefined, `a point of room ${a.id} hits its outline`);
  await page.mouse.click(pa[0], pa[1]);
  await page.waitForSelector(`#row-${a.id}.selected`);
  check((await page.textContent("#details-title")) === `Room ${a.id}`, "details show the clicked room");
  check((await page.inputValue("#type-select")) === a.type, `type list shows ${a.type}`);

  // 2. Change its type.
  const newType = a.type === "kitchen" ? "office" : "kitchen";
  await page.selectOption("#type-select", newType);
  await pending(1);
  check((await page.textContent(`#row-${a.id} td:nth-child(2)`)) === newType, "the room list shows the new type");

  // 3. Drag room b's centre onto open floor inside room c.
  const from = await page.locator(`#centre-${b.id}`).boundingBox();
  const target = await pointIn(c.id, true);
  check(target !== null, `room ${c.id} has open navigable floor under its outline`);
  const to = target.screen;
  await page.mouse.move(from.x + from.width / 2, from.y + from.height / 2);
  await page.mouse.down();
  await page.mouse.move(to[0], to[1], { steps: 12 });
  await page.mouse.up();
  await pending(2);

  // 4. Add a closet inside room a.
  await page.click("#add");
  await page.selectOption("#add-type", "closet");
  await page.mouse.click(pa[0], pa[1]);
  await pending(3);
  const addedTitle = await page.textContent("#details-title");
  check(/^Room \d+$/.test(addedTitle), `the added room is selected (${addedTitle})`);
  const addedId = Number(addedTitle.split(" ")[1]);
  check(!before.rooms.some((r) => r.id === addedId), `the added room has a new id (${addedId})`);

  // 5. Delete room c from the list, then undo that.
  await page.click(`#row-${c.id}`);
  await page.click("#delete");
  await pending(4);
  check((await page.locator(`#row-${c.id}`).count()) === 0, "the deleted room left the list");
  await page.click("#undo");
  await pending(3);
  check((await page.locator(`#row-${c.id}`).count()) === 1, "undo brought it back");

  // 6. Save.
  check(JSON.stringify(read()) === JSON.stringify(before), "nothing written before Save");
  await page.click("#save");
  await page.waitForFunction(() => /^saved 3 edits/.test(document.getElementById("status").textContent), null, {
    timeout: 10000,
  });
  await pending(0);
  if (screenshot) await page.screenshot({ path: screenshot });

  const after = read();
  const room = (l, id) => l.rooms.find((r) => r.id === id);
  check(room(after, a.id).type === newType && room(after, a.id).source === "manual", `room ${a.id} is a manual ${newType}`);
  const moved = room(after, b.id);
  check(moved.source === "manual", `room ${b.id} is manual after the move`);
  // The drop cell's centre in scene metres (the map's frame from the page):
  // it is navigable, so the centre lands on it (to the millimetre rounding).
  const g = await page.evaluate(async () => (await (await fetch("/api/state")).json()).grid);
  const drop = [g.origin[0] + target.map[0] * g.cell, g.origin[1] + target.map[1] * g.cell];
  const off = Math.hypot(moved.center[0] - drop[0], moved.center[2] - drop[1]);
  check(off <= 0.002, `room ${b.id}'s centre is on the cell it was dropped on (${off.toFixed(4)} m away)`);
  check(
    Math.hypot(moved.center[0] - b.center[0], moved.center[2] - b.center[2]) > 0.5,
    `room ${b.id}'s centre moved`
  );
  check(JSON.stringify(moved.navigable_center) === JSON.stringify(moved.center), "the moved centre is navigable");
  const closet = room(after, addedId);
  check(closet && closet.type === "closet" && closet.source === "manual", "the closet was added");
  check(JSON.stringify(closet.navigable_center) === JSON.stringify(closet.center), "the added centre is navigable");
  check(JSON.stringify(room(after, c.id)) === JSON.stringify(c), `room ${c.id} is untouched (deletion undone)`);
  check(after.removed.length === before.removed.length, "nothing recorded as removed");
  for (const r of before.rooms.filter((r) => ![a.id, b.id].includes(r.id))) {
    check(JSON.stringify(room(after, r.id)) === JSON.stringify(r), `room ${r.id} unchanged`);
  }

  // 7. The command line's rerun keeps the hand edits.
  execFileSync(bin, ["auto", scene, "--json"], { stdio: ["ignore", "ignore", "inherit"] });
  const rerun = read();
  check(room(rerun, a.id)?.type === newType, `room ${a.id} is still a ${newType} after auto`);
  check(room(rerun, addedId)?.type === "closet", "the closet survives auto");
  check(JSON.stringify(room(rerun, b.id)?.center) === JSON.stringify(moved.center), "the moved centre survives auto");

  check(problems.length === 0, problems.join("; "));
  console.log(
    `browser e2e: room ${a.id} → ${newType}, room ${b.id} moved ${Math.hypot(moved.center[0] - b.center[0], moved.center[2] - b.center[2]).toFixed(2)} m, closet ${addedId} added, delete undone, saved, kept by auto`
  );
} catch (e) {
  failed = e;
} finally {
  await browser.close();
  server.kill();
}
if (failed) {
  console.error(`browser e2e: ${failed.message}`);
  process.exit(1);
}
