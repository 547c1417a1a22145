// The annotation page: draws the server's draft (landmarks.json with the
// unsaved edits applied) over the level's navigable map and posts edits.
// The server validates, snaps and keeps the edits; this page keeps only the
// view (level, selection, zoom).
"use strict";

const SVG = "http://www.w3.org/2000/svg";
const $ = (id) => document.getElementById(id);

let state = null;
let level = 0;
let selected = null;
let adding = false;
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
    $("title").textContent = `rooms of ${s.scene}`;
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
    view = { x: 0, y: 0, w: s.grid.width, h: s.grid.height };
  }
  if (s.added !== undefined) {
    selected = s.added;
    setAdding(false);
  }
  if (selected !== null && !s.rooms.some((r) => r.id === selected)) selected = null;
  render();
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
    const d = cells(0.12);
    const box = element("rect", { class: "object", x: u - d, y: v - d, width: 2 * d, height: 2 * d }, objects);
    element("title", {}, box).textContent = `${o.category} (object ${o.id})`;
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

  const room = s.rooms.find((r) => r.id === selected);
  $("details-title").textContent = room ? `Room ${room.id}` : "No room selected";
  $("type-row").hidden = !room;
  $("facts").replaceChildren();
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
    for (const [k, v] of facts) {
      const dt = document.createElement("dt");
      dt.textContent = k;
      const dd = document.createElement("dd");
      dd.textContent = v;
      $("facts").append(dt, dd);
    }
  }
  $("pending").replaceChildren(
    ...s.pending.map((p) => {
      const li = document.createElement("li");
      li.textContent = p;
      return li;
    })
  );
  $("delete").disabled = !room;
  $("undo").disabled = s.pending.length === 0;
  $("save").disabled = s.pending.length === 0 && s.exists;
  $("save").textContent = s.pending.length ? `Save (${s.pending.length})` : "Save";
  $("conflict").hidden = !s.conflict;
  $("conflict").textContent = s.conflict || "";
}

function select(id) {
  selected = id;
  const room = state.rooms.find((r) => r.id === id);
  if (room && room.level !== level) {
    level = room.level;
    $("level").value = String(level);
  }
  render();
}

function setAdding(on) {
  adding = on;
  $("add").classList.toggle("active", on);
  $("map").classList.toggle("adding", on);
}

function save() {
  return post("/api/save", {}, (s) => `saved ${s.saved} edit${s.saved === 1 ? "" : "s"} to ${s.file}`);
}

function undo() {
  return post("/api/undo", {}, (s) => `undone; ${s.pending.length} unsaved`);
}

function remove() {
  if (selected !== null) edit({ op: "remove", room: selected });
}

function setup() {
  const svg = $("map");
  svg.addEventListener("pointerdown", (e) => {
    if (!state || e.button !== 0) return;
    const id = e.target.dataset.room;
    press = {
      x: e.clientX,
      y: e.clientY,
      moved: false,
      room: id === undefined ? null : Number(id),
      centre: e.target.classList.contains("centre"),
      view: { ...view },
    };
    if (press.centre) select(press.room);
    svg.setPointerCapture(e.pointerId);
  });
  svg.addEventListener("pointermove", (e) => {
    if (!press) return;
    if (Math.hypot(e.clientX - press.x, e.clientY - press.y) > 3) press.moved = true;
    if (!press.moved) return;
    if (press.centre && !adding) {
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
    render();
  });
  $("type-select").addEventListener("change", () => {
    if (selected !== null) edit({ op: "set_type", room: selected, type: $("type-select").value });
  });
  $("add").addEventListener("click", () => setAdding(!adding));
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
    } else if (e.key === "Escape") {
      setAdding(false);
      select(null);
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
