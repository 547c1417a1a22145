// End-to-end test of `mklandmarks serve` in Debian's headless Chromium:
// select a room by clicking it on the map, change its type, drag another
// room's centre, add a room, delete one and undo that, save; then check
// landmarks.json on disk, and that a rerun of `mklandmarks auto` keeps the
// edits.
//
//   node annotate.mjs MKLANDMARKS SCENE_DIR [SCREENSHOT.png]
//
// Exits non-zero with a message on the first failed check.
import { execFileSync } from "node:child_process";
import fs from "node:fs";
import path from "node:path";
import { check, runTest, openPage, pending as pendingEdits, pointIn as pointInRoom, drag } from "./page.mjs";

const [bin, scene, screenshot] = process.argv.slice(2);
if (!bin || !scene) {
  console.error("usage: node annotate.mjs MKLANDMARKS SCENE_DIR [SCREENSHOT.png]");
  process.exit(2);
}
const file = path.join(scene, "landmarks.json");
const read = () => JSON.parse(fs.readFileSync(file, "utf8"));

await runTest("browser e2e", bin, scene, async (browser, url) => {
  const before = read();
  const onLevel0 = before.rooms.filter((r) => r.level === 0 && r.polygon.length >= 3);
  check(onLevel0.length >= 3, `at least 3 rooms with outlines on level 0 (have ${onLevel0.length})`);
  const [a, b, c] = onLevel0;
  const { page, problems } = await openPage(browser, url);
  await page.waitForSelector(`#centre-${a.id}`);
  const pending = (n) => pendingEdits(page, n);
  const pointIn = (room, open) => pointInRoom(page, room, open ? 3 : 0);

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
  await drag(page, [from.x + from.width / 2, from.y + from.height / 2], to);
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
});
