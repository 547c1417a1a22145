// End-to-end test of the objects layer of `mklandmarks serve` in Debian's
// headless Chromium, on a scene folder holding object proposals (`mklandmarks
// object propose`) and rooms (`mklandmarks auto`): label a proposal by
// clicking it, draw a new box over open floor, turn, resize and move it,
// delete another proposal and undo that, save; then check objects.json and
// the semantic files on disk, and that `mkepisodes` makes episodes whose
// goals are exactly those two objects.
//
//   node objects.mjs MKLANDMARKS MKEPISODES SCENE_DIR [SCREENSHOT.png]
//
// Exits non-zero with a message on the first failed check.
import { execFileSync } from "node:child_process";
import fs from "node:fs";
import os from "node:os";
import path from "node:path";
import zlib from "node:zlib";
import { check, runTest, openPage, pending, pointIn, pointOn, drag } from "./page.mjs";

const [bin, mkepisodes, scene, screenshot] = process.argv.slice(2);
if (!bin || !mkepisodes || !scene) {
  console.error("usage: node objects.mjs MKLANDMARKS MKEPISODES SCENE_DIR [SCREENSHOT.png]");
  process.exit(2);
}
const file = path.join(scene, "objects.json");
const read = () => JSON.parse(fs.readFileSync(file, "utf8"));
const marks = JSON.parse(fs.readFileSync(path.join(scene, "landmarks.json"), "utf8"));
const yawOf = (q) => (2 * Math.atan2(q[1], q[3]) * 180) / Math.PI;

await runTest("browser e2e (objects)", bin, scene, async (browser, url) => {
  const before = read();
  check(
    before.objects.every((o) => o.source === "proposed" && o.category === "unknown"),
    "the folder holds only unlabelled proposals"
  );
  // Rooms on the main navigable island (their objects can be goals).
  const reachable = marks.rooms.filter((r) => r.navigable && r.level === 0 && r.polygon.length >= 3);
  const byFootprint = (list) => [...list].sort((a, b) => b.footprint_m2 - a.footprint_m2);
  const candidates = byFootprint(before.objects.filter((o) => reachable.some((r) => r.id === o.room)));
  check(candidates.length >= 2, `two proposals in reachable rooms (have ${candidates.length})`);
  const [labelled, other] = candidates;
  const { page, problems } = await openPage(browser, url);
  await page.waitForSelector(`#object-${labelled.id}`);

  // 1. Click the largest reachable proposal on the map and name it.
  const at = await pointOn(page, `object-${labelled.id}`);
  check(at !== null, `a point of proposal ${labelled.id} hits its box`);
  await page.mouse.click(at[0], at[1]);
  await page.waitForSelector(`#object-row-${labelled.id}.selected`);
  check((await page.textContent("#details-title")) === `Object ${labelled.id}`, "details show the clicked object");
  check((await page.inputValue("#object-category")) === "unknown", "a proposal is `unknown`");
  await page.selectOption("#object-category", "table");
  await pending(page, 1);
  check((await page.textContent(`#object-row-${labelled.id} td:nth-child(2)`)) === "table", "the list shows the label");

  // 2. Draw a sofa over open floor of a reachable room (every map cell 10
  // around the drag is navigable, so the mesh has nothing under the box).
  let open = null;
  for (const r of reachable) {
    open = await pointIn(page, r.id, 10);
    if (open) break;
  }
  check(open !== null, "a reachable room has open floor 10 cells around a point");
  const px = open.cellPixels;
  await page.click("#draw");
  await page.selectOption("#draw-category", "sofa");
  const [sx, sy] = open.screen;
  await drag(page, [sx - 6 * px, sy - 4 * px], [sx + 6 * px, sy + 4 * px]);
  await pending(page, 2);
  const drawnTitle = await page.textContent("#details-title");
  check(/^Object \d+$/.test(drawnTitle), `the drawn box is selected (${drawnTitle})`);
  const sofaId = Number(drawnTitle.split(" ")[1]);
  check(!before.objects.some((o) => o.id === sofaId), `the drawn box has a new id (${sofaId})`);
  const bottom = Number(await page.inputValue("#object-bottom"));
  const top = Number(await page.inputValue("#object-top"));
  check(Math.abs(top - bottom - 0.8) < 1e-9, `over open floor the box is 0.8 m high (${bottom}–${top})`);
  const drawnWidth = Number(await page.inputValue("#object-width"));

  // 3. Turn it to 30°, 4. drag its corner outwards, 5. move it.
  await page.fill("#object-yaw", "30");
  await page.press("#object-yaw", "Tab");
  await pending(page, 3);
  const handle = await page.locator("#object-handle").boundingBox();
  const h = [handle.x + handle.width / 2, handle.y + handle.height / 2];
  const sofaBox = await page.locator(`#object-${sofaId}`).boundingBox();
  const c = [sofaBox.x + sofaBox.width / 2, sofaBox.y + sofaBox.height / 2];
  // Out along the centre-to-corner line, by a third.
  await drag(page, h, [h[0] + (h[0] - c[0]) / 3, h[1] + (h[1] - c[1]) / 3]);
  await pending(page, 4);
  const grownWidth = Number(await page.inputValue("#object-width"));
  check(grownWidth > drawnWidth * 1.2, `the corner drag made it wider (${drawnWidth} → ${grownWidth} m)`);
  const state = () => page.evaluate(async () => (await fetch("/api/state")).json());
  const [cx, , cz] = (await state()).objects.find((o) => o.id === sofaId).center;
  const grab = await pointOn(page, `object-${sofaId}`);
  await drag(page, grab, [grab[0] - 3 * px, grab[1]]);
  await pending(page, 5);

  // 6. Delete another proposal from the list, then undo that.
  await page.click(`#object-row-${other.id}`);
  await page.click("#delete");
  await pending(page, 6);
  check((await page.locator(`#object-row-${other.id}`).count()) === 0, "the deleted object left the list");
  await page.click("#undo");
  await pending(page, 5);
  check((await page.locator(`#object-row-${other.id}`).count()) === 1, "undo brought it back");

  // 7. Save: objects.json and the semantic files.
  check(JSON.stringify(read()) === JSON.stringify(before), "nothing written before Save");
  await page.click("#save");
  await page.waitForFunction(
    () => /^saved 5 edits; semantic files rewritten/.test(document.getElementById("status").textContent),
    null,
    { timeout: 60000 }
  );
  await pending(page, 0);
  if (screenshot) {
    await page.click(`#object-row-${sofaId}`);
    await page.screenshot({ path: screenshot });
  }
  check(problems.length === 0, problems.join("; "));

  const after = read();
  const find = (id) => after.objects.find((o) => o.id === id);
  const table = find(labelled.id);
  check(table.category === "table" && table.source === "annotated", `object ${labelled.id} is an annotated table`);
  check(JSON.stringify(table.proposed_obb) === JSON.stringify(labelled.obb), "the proposal's box is remembered");
  check(JSON.stringify(table.obb) === JSON.stringify(labelled.obb), "labelling did not move the box");
  const sofa = find(sofaId);
  check(sofa && sofa.category === "sofa" && sofa.source === "annotated", "the sofa was added");
  check(Math.abs(yawOf(sofa.obb.rotation_xyzw) - 30) < 1e-6, `the sofa is turned 30° (${yawOf(sofa.obb.rotation_xyzw)})`);
  check(Math.abs(2 * sofa.obb.half_extents[0] - grownWidth) < 0.002, "the saved width is the one shown");
  check(Math.abs(2 * sofa.obb.half_extents[1] - 0.8) < 1e-9, "the saved height is 0.8 m");
  // Moved 3 cells towards −x (west) after the corner drag, the plan's z kept.
  const cell = (await state()).grid.cell;
  const moved = sofa.obb.center[0] - cx;
  check(Math.abs(moved + 3 * cell) < cell / 2 && Math.abs(sofa.obb.center[2] - cz) < 0.002, `the sofa moved 3 cells west (${moved.toFixed(3)} m)`);
  for (const o of before.objects.filter((o) => o.id !== labelled.id)) {
    check(JSON.stringify(find(o.id)) === JSON.stringify(o), `object ${o.id} unchanged`);
  }
  check(!after.rejected_proposals || after.rejected_proposals.length === 0, "nothing recorded as removed");
  const semantic = fs.readFileSync(path.join(scene, "scene.semantic.txt"), "utf8");
  // The drawn sofa stands on open floor: no mesh of its own to label.
  check(semantic.includes(`${labelled.id + 1},`) && /"table"/.test(semantic), "the semantic table names the table");
  check(fs.existsSync(path.join(scene, "scene.semantic.glb")), "the semantic mesh was written");

  // 8. Episodes whose goals are those two objects.
  const out = fs.mkdtempSync(path.join(os.tmpdir(), "objects-e2e-"));
  execFileSync(mkepisodes, [scene, "--out", out, "--episodes-per-scene", "40", "--splits", "val=1", "--min-geodesic", "1"], {
    stdio: ["ignore", "ignore", "inherit"],
  });
  const content = path.join(out, "val", "content");
  const episodes = [];
  const goals = new Set();
  for (const f of fs.readdirSync(content)) {
    const d = JSON.parse(zlib.gunzipSync(fs.readFileSync(path.join(content, f))));
    episodes.push(...d.episodes);
    for (const list of Object.values(d.goals_by_category)) for (const g of list) goals.add(`${g.object_category}:${g.object_id}`);
  }
  fs.rmSync(out, { recursive: true, force: true });
  check(episodes.length > 0, "mkepisodes made episodes");
  const cats = new Set(episodes.map((e) => e.object_category));
  check([...cats].every((c) => c === "table" || c === "sofa"), `episodes look for the table or the sofa (${[...cats]})`);
  check(
    goals.size === 2 && goals.has(`table:${labelled.id}`) && goals.has(`sofa:${sofaId}`),
    `the goals are objects ${labelled.id} and ${sofaId} (${[...goals]})`
  );
  console.log(
    `browser e2e (objects): proposal ${labelled.id} labelled table, sofa ${sofaId} drawn 0.8 m high, turned 30°, widened to ${grownWidth} m, moved; delete undone; saved with semantic files; ${episodes.length} episodes (${[...cats].join(", ")})`
  );
});
