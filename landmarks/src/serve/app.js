// The annotation page: draws the server's draft (landmarks.json and
// objects.json with the unsaved edits applied) over the level's navigable
// map and posts edits.
// The server validates, snaps and keeps the edits; this page keeps only the
// view (level, selection, zoom).
"use strict";

const SVG = "http://www.w3.org/2000/svg";
const $ = (id) => document.getElementById(id);

let state = null;
let level = 0;
let selected = null; // a room id
let selectedObject = null; // an object id (never both)
let adding = false;
let drawing = false;
let view = null; // viewBox {x, y, w, h} in grid cells
let press = null; // the pointer gesture in progress

function hue(id) {
  return (id * 137.508) % 360;
}

// Scene (x, z) <-> map units (grid cells; north, -z, is up).
function toMap(x, z) {
  const g = state.grid;
  return [(x - g.origin[0]) / g.cell, (z - g.origin[1]) / g.cell];
}
function toScene(u, v) {
  const g = state.grid;
  return [g.origin[0] + u * g.cell, g.origin[1] + v * g.cell];
}
function pointerOnMap(e) {
  const svg = $("map");
  const p = svg.createSVGPoint();
  p.x = e.clientX;
  p.y = e.clientY;
  const q = p.matrixTransform(svg.getScreenCTM().inverse());
  return [q.x, q.y];
}

function status(text, error) {
  const s = $("status");
  s.textContent = text;
  s.classList.toggle("error", !!error);
}

async function call(path, body) {
  const options =
    body === undefined
      ? {}
      : { method: "POST", headers: { "Content-Type": "application/json" }, body: JSON.stringify(body) };
  const response = await fetch(path, options);
  let reply;
  try {
    reply = await response.json();
  } catch (_) {
    reply = { error: `HTTP ${response.status}` };
  }
  if (!response.ok) throw new Error(reply.error || `HTTP ${response.status}`);
  return reply;
}

// POST and show the new draft; errors go to the status line.
async function post(path, body, done) {
  try {
    const s = await call(path, body);
    show(s);
    status(done ? done(s) : "", false);
    return s;
  } catch (e) {
    status(e.message, true);
    if (state) render(); // undo an optimistic drag
    return null;
  }
}

function edit(body) {
  return post("/api/edit", body, (s) => `${s.pending.length} unsaved edit${s.pending.length === 1 ? "" : "s"}`);
}

function fillSelect(select, names, value) {
  select.replaceChildren(
    ...names.map((n) => {
      const o = document.createElement("option");
      o.value = n;
      o.textContent = n;
      return o;
    })
  );
  if (value !== undefined) select.value = value;
}

function show(s) {
  const first = state === null;
  state = s;
  if (first) {
    $("title").textContent = `rooms and objects of ${s.scene}`;
    document.title = `mklandmarks: ${s.scene}`;
    fillSelect(
      $("level"),
      s.levels.map((l) => String(l.index)),
      String(level)
    );
    [...$("level").options].forEach((o, k) => {
      o.textContent = `${s.levels[k].index} (y ${s.levels[k].height.toFixed(2)} m)`;
    });
    fillSelect($("add-type"), s.vocabulary, "unknown");
    fillSelect($("type-select"), s.vocabulary);
    fillSelect($("draw-category"), s.object_vocabulary, s.object_vocabulary[0]);
    // Proposals are `unknown` until someone names them.
    fillSelect($("object-category"), ["unknown", ...s.object_vocabulary]);
    $("object-category").options[0].disabled = true;
    view = { x: 0, y: 0, w: s.grid.width, h: s.grid.height };
  }
  if (s.added !== undefined) {
    selected = s.added;
    selectedObject = null;
    setAdding(false);
  }
  if (s.added_object !== undefined) {
    selectedObject = s.added_object;
    selected = null;
  }
  if (selected !== null && !s.rooms.some((r) => r.id === selected)) selected = null;
  if (selectedObject !== null && !s.objects.some((o) => o.id === selectedObject)) selectedObject = null;
  render();
}

// A box's plan point (along its own x, z from its centre) in scene (x, z):
// a turn of yaw about +y takes x to (cos, −sin) and z to (sin, cos).
function boxToScene(o, a, b) {
  const t = (o.yaw_deg * Math.PI) / 180;
  return [o.center[0] + Math.cos(t) * a + Math.sin(t) * b, o.center[2] - Math.sin(t) * a + Math.cos(t) * b];
}
function sceneToBox(o, x, z) {
  const t = (o.yaw_deg * Math.PI) / 180;
  const [dx, dz] = [x - o.center[0], z - o.center[2]];
  return [Math.cos(t) * dx - Math.sin(t) * dz, Math.sin(t) * dx + Math.cos(t) * dz];
}

function element(name, attrs, parent) {
  const e = document.createElementNS(SVG, name);
  for (const [k, v] of Object.entries(attrs)) e.setAttribute(k, v);
  if (parent) parent.appendChild(e);
  return e;
}

function render() {
  const s = state;
  const g = s.grid;
  const svg = $("map");
  svg.setAttribute("viewBox", `${view.x} ${view.y} ${view.w} ${view.h}`);
  const img = $("map-image");
  img.setAttribute("href", `/map/${level}.png`);
  img.setAttribute("width", g.width);
  img.setAttribute("height", g.height);
  const cells = (metres) => metres / g.cell;

  const rooms = $("rooms");
  const centres = $("centres");
  const objects = $("objects");
  rooms.replaceChildren();
  centres.replaceChildren();
  objects.replaceChildren();
  for (const r of s.rooms.filter((r) => r.level === level)) {
    const mine = r.id === selected;
    if (r.polygon.length >= 3) {
      const poly = element(
        "polygon",
        {
          id: `room-${r.id}`,
          class: mine ? "room selected" : "room",
          points: r.polygon.map(([x, z]) => toMap(x, z).join(",")).join(" "),
          fill: `hsl(${hue(r.id)}, 60%, 70%)`,
          "data-room": r.id,
        },
        rooms
      );
      element("title", {}, poly).textContent = `room ${r.id}: ${r.type}`;
    }
    const [u, v] = toMap(r.center[0], r.center[2]);
    element(
      "circle",
      { id: `centre-${r.id}`, class: mine ? "centre selected" : "centre", cx: u, cy: v, r: cells(0.2), "data-room": r.id },
      centres
    );
    const label = element(
      "text",
      { class: "label", x: u, y: v + cells(0.55), "text-anchor": "middle", "font-size": cells(0.36) },
      centres
    );
    label.textContent = `${r.id} ${r.type}`;
  }
  for (const o of s.objects.filter((o) => o.level === level)) {
    const [u, v] = toMap(o.center[0], o.center[2]);
    const mine = o.id === selectedObject;
    const cls = `object${o.source === "proposed" ? " proposal" : ""}${mine ? " selected" : ""}`;
    let box;
    if (o.plan) {
      const points = o.plan.map(([x, z]) => toMap(x, z).join(",")).join(" ");
      box = element("polygon", { id: `object-${o.id}`, class: cls, points, "data-object": o.id }, objects);
    } else {
      const d = cells(0.12);
      box = element("rect", { id: `object-${o.id}`, class: cls, x: u - d, y: v - d, width: 2 * d, height: 2 * d, "data-object": o.id }, objects);
    }
    element("title", {}, box).textContent = `object ${o.id}: ${o.category} (${o.source ?? "?"})`;
    const label = element(
      "text",
      { class: "object-label", x: u, y: v, "text-anchor": "middle", "dominant-baseline": "middle", "font-size": cells(0.18) },
      objects
    );
    label.textContent = o.category === "unknown" ? `${o.id}` : `${o.id} ${o.category}`;
    if (mine && o.half_extents) {
      const [hu, hv] = toMap(...boxToScene(o, o.half_extents[0], o.half_extents[2]));
      element("circle", { id: "object-handle", class: "handle", cx: hu, cy: hv, r: cells(0.1), "data-handle": o.id }, objects);
    }
  }

  const body = $("room-list").querySelector("tbody");
  body.replaceChildren(
    ...s.rooms.map((r) => {
      const tr = document.createElement("tr");
      tr.id = `row-${r.id}`;
      if (r.id === selected) tr.className = "selected";
      for (const text of [r.id, r.type, r.level, r.area_m2.toFixed(1), r.source]) {
        const td = document.createElement("td");
        td.textContent = text;
        tr.appendChild(td);
      }
      tr.addEventListener("click", () => select(r.id));
      return tr;
    })
  );

  const objectBody = $("object-list").querySelector("tbody");
  objectBody.replaceChildren(
    ...s.objects.map((o) => {
      const tr = document.createElement("tr");
      tr.id = `object-row-${o.id}`;
      if (o.id === selectedObject) tr.className = "selected";
      for (const text of [o.id, o.category, o.source ?? "", o.room ?? ""]) {
        const td = document.createElement("td");
        td.textContent = text;
        tr.appendChild(td);
      }
      tr.addEventListener("click", () => selectObject(o.id));
      return tr;
    })
  );

  const room = s.rooms.find((r) => r.id === selected);
  const object = s.objects.find((o) => o.id === selectedObject);
  $("details-title").textContent = room ? `Room ${room.id}` : object ? `Object ${object.id}` : "Nothing selected";
  $("type-row").hidden = !room;
  $("object-fields").hidden = !object;
  $("facts").replaceChildren();
  const addFacts = (facts) => {
    for (const [k, v] of facts) {
      const dt = document.createElement("dt");
      dt.textContent = k;
      const dd = document.createElement("dd");
      dd.textContent = v;
      $("facts").append(dt, dd);
    }
  };
  if (object) {
    $("object-category").value = object.category;
    const h = object.half_extents;
    const fields = h
      ? {
          "object-width": 2 * h[0],
          "object-depth": 2 * h[2],
          "object-bottom": object.center[1] - h[1],
          "object-top": object.center[1] + h[1],
          "object-yaw": object.yaw_deg,
        }
      : {};
    for (const [id, value] of Object.entries(fields)) {
      // Not under the user's typing.
      if (document.activeElement !== $(id)) $(id).value = Number(value.toFixed(3));
    }
    for (const id of ["object-width", "object-depth", "object-bottom", "object-top", "object-yaw"]) $(id).disabled = !h;
    addFacts([
      ["centre", object.center.map((c) => c.toFixed(2)).join(", ")],
      ["level", object.level],
      ["room", object.room ?? "none"],
      ["source", object.source ?? "not recorded"],
    ]);
  }
  if (room) {
    $("type-select").value = room.type;
    const names = room.objects.map((id) => s.objects.find((o) => o.id === id)?.category ?? `#${id}`);
    const facts = [
      ["centre", room.center.map((c) => c.toFixed(2)).join(", ")],
      ["navigable", room.navigable === undefined ? "not checked" : room.navigable ? "yes (main island)" : "off the main island"],
      ["area", `${room.area_m2.toFixed(1)} m²`],
      ["source", room.source],
      ["objects", names.length ? names.join(", ") : "none"],
    ];
    addFacts(facts);
  }
  $("pending").replaceChildren(
    ...s.pending.map((p) => {
      const li = document.createElement("li");
      li.textContent = p;
      return li;
    })
  );
  $("delete").disabled = !room && !object;
  $("undo").disabled = s.pending.length === 0;
  $("save").disabled = s.pending.length === 0 && s.exists;
  $("save").textContent = s.pending.length ? `Save (${s.pending.length})` : "Save";
  $("conflict").hidden = !s.conflict;
  $("conflict").textContent = s.conflict || "";
}

function showLevel(l) {
  if (l !== level) {
    level = l;
    $("level").value = String(level);
  }
}

function select(id) {
  selected = id;
  if (id !== null) selectedObject = null;
  const room = state.rooms.find((r) => r.id === id);
  if (room) showLevel(room.level);
  render();
}

function selectObject(id) {
  selectedObject = id;
  if (id !== null) selected = null;
  const object = state.objects.find((o) => o.id === id);
  if (object) showLevel(object.level);
  render();
}

function setAdding(on) {
  adding = on;
  if (on) setDrawing(false);
  $("add").classList.toggle("active", on);
  $("map").classList.toggle("adding", on);
}

function setDrawing(on) {
  drawing = on;
  if (on) setAdding(false);
  $("draw").classList.toggle("active", on);
  $("map").classList.toggle("drawing", on);
}

async function save() {
  const s = await post("/api/save", {}, (s) => {
    const what = `saved ${s.saved} edit${s.saved === 1 ? "" : "s"}`;
    return s.semantic ? `${what}; semantic files rewritten (${s.semantic.objects} objects)` : `${what} to ${s.file}`;
  });
  if (s && s.semantic_error) status(s.semantic_error, true);
  return s;
}

function objectEdit(fields) {
  if (selectedObject !== null) edit({ op: "object_set", id: selectedObject, ...fields });
}

function turn(degrees) {
  const o = state.objects.find((o) => o.id === selectedObject);
  if (o && o.half_extents) objectEdit({ yaw_deg: Math.round((o.yaw_deg + degrees) * 1000) / 1000 });
}

function undo() {
  return post("/api/undo", {}, (s) => `undone; ${s.pending.length} unsaved`);
}

function remove() {
  if (selectedObject !== null) edit({ op: "object_remove", id: selectedObject });
  else if (selected !== null) edit({ op: "remove", room: selected });
}

function setup() {
  const svg = $("map");
  svg.addEventListener("pointerdown", (e) => {
    if (!state || e.button !== 0) return;
    const id = e.target.dataset.room;
    const object = e.target.dataset.object ?? e.target.dataset.handle;
    press = {
      x: e.clientX,
      y: e.clientY,
      moved: false,
      room: id === undefined ? null : Number(id),
      centre: e.target.classList.contains("centre"),
      object: object === undefined || adding || drawing ? null : Number(object),
      handle: e.target.dataset.handle !== undefined,
      draw: drawing ? pointerOnMap(e) : null,
      view: { ...view },
    };
    if (press.centre) select(press.room);
    if (press.object !== null && !press.handle) selectObject(press.object);
    svg.setPointerCapture(e.pointerId);
  });
  svg.addEventListener("pointermove", (e) => {
    if (!press) return;
    if (Math.hypot(e.clientX - press.x, e.clientY - press.y) > 3) press.moved = true;
    if (!press.moved) return;
    if (press.draw) {
      const [u, v] = pointerOnMap(e);
      const [u0, v0] = press.draw;
      $("drawing").replaceChildren();
      element("rect", { id: "rubber", class: "rubber", x: Math.min(u, u0), y: Math.min(v, v0), width: Math.abs(u - u0), height: Math.abs(v - v0) }, $("drawing"));
    } else if (press.object !== null) {
      const [u, v] = pointerOnMap(e);
      if (press.handle) {
        const h = $("object-handle");
        h.setAttribute("cx", u);
        h.setAttribute("cy", v);
      } else {
        const [u0, v0] = pointerOnMap({ clientX: press.x, clientY: press.y });
        $(`object-${press.object}`).setAttribute("transform", `translate(${u - u0} ${v - v0})`);
      }
    } else if (press.centre && !adding) {
      const [u, v] = pointerOnMap(e);
      const c = $(`centre-${press.room}`);
      c.setAttribute("cx", u);
      c.setAttribute("cy", v);
    } else {
      const scale = 1 / svg.getScreenCTM().a;
      view.x = press.view.x - (e.clientX - press.x) * scale;
      view.y = press.view.y - (e.clientY - press.y) * scale;
      svg.setAttribute("viewBox", `${view.x} ${view.y} ${view.w} ${view.h}`);
    }
  });
  svg.addEventListener("pointerup", (e) => {
    if (!press) return;
    const p = press;
    press = null;
    const [u, v] = pointerOnMap(e);
    const [x, z] = toScene(u, v);
    $("drawing").replaceChildren();
    if (p.draw) {
      const from = toScene(...p.draw);
      setDrawing(false);
      if (p.moved) edit({ op: "object_add", category: $("draw-category").value, level, from, to: [x, z] });
      return;
    }
    if (p.object !== null) {
      const o = state.objects.find((o) => o.id === p.object);
      if (!p.moved || !o) return;
      if (p.handle) {
        const [a, b] = sceneToBox(o, x, z);
        edit({ op: "object_set", id: o.id, size: [2 * Math.abs(a), 2 * Math.abs(b)] });
      } else {
        const [x0, z0] = toScene(...pointerOnMap({ clientX: p.x, clientY: p.y }));
        edit({ op: "object_set", id: o.id, center: [o.center[0] + x - x0, o.center[2] + z - z0] });
      }
      return;
    }
    if (p.moved) {
      if (p.centre && !adding) edit({ op: "move", room: p.room, to: [x, z] });
      return;
    }
    if (adding) edit({ op: "add", type: $("add-type").value, level, at: [x, z] });
    else select(p.room);
  });
  svg.addEventListener(
    "wheel",
    (e) => {
      if (!state) return;
      e.preventDefault();
      const [u, v] = pointerOnMap(e);
      const f = e.deltaY > 0 ? 1.2 : 1 / 1.2;
      view = { x: u - (u - view.x) * f, y: v - (v - view.y) * f, w: view.w * f, h: view.h * f };
      render();
    },
    { passive: false }
  );
  $("level").addEventListener("change", () => {
    level = Number($("level").value);
    selected = null;
    selectedObject = null;
    render();
  });
  $("type-select").addEventListener("change", () => {
    if (selected !== null) edit({ op: "set_type", room: selected, type: $("type-select").value });
  });
  $("object-category").addEventListener("change", () => objectEdit({ category: $("object-category").value }));
  for (const [id, field] of [
    ["object-bottom", "bottom"],
    ["object-top", "top"],
    ["object-yaw", "yaw_deg"],
  ]) {
    $(id).addEventListener("change", () => objectEdit({ [field]: Number($(id).value) }));
  }
  for (const id of ["object-width", "object-depth"]) {
    $(id).addEventListener("change", () => objectEdit({ size: [Number($("object-width").value), Number($("object-depth").value)] }));
  }
  $("add").addEventListener("click", () => setAdding(!adding));
  $("draw").addEventListener("click", () => setDrawing(!drawing));
  $("delete").addEventListener("click", remove);
  $("undo").addEventListener("click", undo);
  $("save").addEventListener("click", save);
  document.addEventListener("keydown", (e) => {
    if (e.target.tagName === "SELECT" || e.target.tagName === "INPUT") return;
    const ctrl = e.ctrlKey || e.metaKey;
    if (ctrl && e.key === "z") {
      e.preventDefault();
      undo();
    } else if (ctrl && e.key === "s") {
      e.preventDefault();
      save();
    } else if (e.key === "Delete" || e.key === "Backspace") {
      remove();
    } else if (e.key === "a" && !ctrl) {
      setAdding(!adding);
    } else if (e.key === "b" && !ctrl) {
      setDrawing(!drawing);
    } else if (e.key.toLowerCase() === "r" && !ctrl) {
      turn(e.shiftKey ? -15 : 15);
    } else if (e.key === "Escape") {
      setAdding(false);
      setDrawing(false);
      select(null);
      selectObject(null);
    }
  });
  call("/api/state")
    .then((s) => {
      level = s.levels.length ? s.levels[0].index : 0;
      show(s);
      if (s.conflict) status("the file changed on disk; see above", true);
      else if (!s.exists) status("no landmarks.json yet: these are the automatic rooms; Save writes them", false);
    })
    .catch((e) => status(e.message, true));
}

setup();
