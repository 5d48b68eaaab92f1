// The marking widget: where can the robot reach? Click query points, or paint the region on
// the grid, on the table as the demonstrations' camera sees it (plane.js), by mouse, touch or
// keyboard. The estimation page, a pre-study trial and an adaptive calibration page (an
// estimate after each motion) all mark with it, so an answer means the same on each.
//
// `content` is the estimation page's content: { mode, grid, arm, view, view_up, query_points,
// brush_radius }. The answer is the estimation page's: { points } or { mask, strokes }. A
// widget can start from an earlier answer (a draft, or the previous adaptive estimate), and
// says when its answer changed (to save the draft).
import { h, paragraphs, actions, errorLine, busy, liveRegion } from "./dom.js";
import {
  makeView, drawTable, drawGridLines, fillCells, fitCanvas,
  arrowDirection, nextInDirection, drawFocusRing, describeFromBase,
} from "../plane.js";

const r5 = (v) => Math.round(v * 1e5) / 1e5;
const MAX_STROKE_POINTS = 1500;

function segmentDistance(px, py, ax, ay, bx, by) {
  const dx = bx - ax; const dy = by - ay;
  const len2 = dx * dx + dy * dy;
  const t = len2 > 0 ? Math.max(0, Math.min(1, ((px - ax) * dx + (py - ay) * dy) / len2)) : 0;
  const qx = ax + t * dx - px; const qy = ay + t * dy - py;
  return Math.sqrt(qx * qx + qy * qy);
}

function queryPoints(c, view, canvas, side, counter, keysHelp, live, start, changed) {
  const grid = c.grid;
  const known = new Set(c.query_points.map((q) => q.id));
  const selected = new Set(start && Array.isArray(start.points) ? start.points.filter((id) => known.has(id)) : []);
  let hover = null;
  let focused = null;
  const points = () => c.query_points.map((q) => { const [px, py] = view.toPx(q.x, q.y); return { q, px, py }; });
  const describePoint = (q) => `Point ${c.query_points.indexOf(q) + 1} of ${c.query_points.length}, ${describeFromBase(view, c.arm, q.x, q.y)}: ${selected.has(q.id) ? "selected" : "not selected"}.`;
  canvas.setAttribute("aria-label", `The robot's table as in the videos, with ${c.query_points.length} points. Arrow keys move between points, Space or Enter selects or unselects the point.`);
  keysHelp.textContent = "With the keyboard: Tab to the table, move between points with the arrow keys and press Space or Enter to select or unselect one.";
  const pick = (event) => {
    const [ex, ey] = view.eventToPx(event);
    let best = null; let bestD = 16;
    for (const q of c.query_points) {
      const [px, py] = view.toPx(q.x, q.y);
      const d = Math.hypot(px - ex, py - ey);
      if (d < bestD) { best = q; bestD = d; }
    }
    return best;
  };
  const draw = () => {
    drawTable(view, grid);
    for (const q of c.query_points) {
      const [px, py] = view.toPx(q.x, q.y);
      const on = selected.has(q.id);
      view.ctx.beginPath(); view.ctx.arc(px, py, hover === q.id ? 11 : 9, 0, 2 * Math.PI);
      view.ctx.fillStyle = on ? "#2f6fde" : "#ffffff"; view.ctx.fill();
      view.ctx.lineWidth = 2; view.ctx.strokeStyle = on ? "#1d4a9e" : "#8a93a3"; view.ctx.stroke();
      if (on) {
        view.ctx.strokeStyle = "#fff"; view.ctx.lineWidth = 2.2;
        view.ctx.beginPath(); view.ctx.moveTo(px - 4, py); view.ctx.lineTo(px - 1, py + 3.5); view.ctx.lineTo(px + 4.5, py - 3.5); view.ctx.stroke();
      }
      if (focused === q && document.activeElement === canvas) drawFocusRing(view, px, py, 15);
    }
    counter.textContent = `${selected.size} of ${c.query_points.length} points selected.`;
  };
  canvas.addEventListener("mousemove", (e) => {
    const q = pick(e); const id = q ? q.id : null;
    canvas.style.cursor = q ? "pointer" : "default";
    if (id !== hover) { hover = id; draw(); }
  });
  canvas.addEventListener("click", (e) => {
    const q = pick(e);
    if (!q) return;
    if (selected.has(q.id)) selected.delete(q.id); else selected.add(q.id);
    focused = q;
    draw();
    changed();
  });
  canvas.addEventListener("keydown", (e) => {
    if (!c.query_points.length) return;
    if (arrowDirection(e.key)) {
      e.preventDefault();
      const all = points();
      const from = focused ? all.find((p) => p.q === focused) : null;
      const next = from ? nextInDirection(all, from, e.key) : all[0];
      if (next) { focused = next.q; draw(); live.say(describePoint(focused)); } else live.say("No point further that way.");
    } else if (e.key === " " || e.key === "Enter") {
      e.preventDefault();
      if (!focused) { focused = c.query_points[0]; draw(); live.say(describePoint(focused)); return; }
      if (selected.has(focused.id)) selected.delete(focused.id); else selected.add(focused.id);
      draw();
      changed();
      live.say(`${describePoint(focused)} ${selected.size} of ${c.query_points.length} points selected.`);
    }
  });
  canvas.addEventListener("focus", () => {
    if (!focused && c.query_points.length) focused = points().sort((a, b) => a.py - b.py || a.px - b.px)[0].q;
    draw();
    if (focused) live.say(describePoint(focused));
  });
  canvas.addEventListener("blur", () => draw());
  side.append(
    h("ul", { class: "legend" },
      h("li", {}, h("span", { class: "swatch", style: "background:#2f6fde;border-radius:50%" }), "the robot can reach this point"),
      h("li", {}, h("span", { class: "swatch", style: "background:#fff;border-radius:50%" }), "the robot cannot reach it")),
    counter,
    keysHelp,
  );
  return { draw, answer: () => ({ points: [...selected] }) };
}

// An earlier drawing answer to start from, when it fits this grid: its mask and its strokes
// (kept, so the strokes still account for every painted cell).
function startDrawing(start, rows, cols) {
  const fits = start && Array.isArray(start.mask) && start.mask.length === rows && Array.isArray(start.strokes)
    && start.mask.every((row) => typeof row === "string" && row.length === cols && /^[01]*$/.test(row));
  const mask = new Uint8Array(rows * cols);
  if (!fits) return { mask, strokes: [] };
  start.mask.forEach((row, r) => { for (let cc = 0; cc < cols; cc += 1) mask[r * cols + cc] = row[cc] === "1" ? 1 : 0; });
  return { mask, strokes: start.strokes.filter((st) => st && Array.isArray(st.points) && st.points.length) };
}

function drawing(c, view, canvas, side, counter, keysHelp, live, start, changed) {
  const grid = c.grid;
  const [rows, cols] = grid.shape;
  const { mask, strokes } = startDrawing(start, rows, cols);
  const t0 = performance.now();
  let tool = "paint";
  let size = 2;
  let stroke = null;
  let cursor = null;
  const [ex0, ex1, ey0, ey1] = grid.extent;
  // The keyboard's cursor, in plane metres: the middle of the table to begin with.
  let keyCursor = [(ex0 + ex1) / 2, (ey0 + ey1) / 2];
  let keyStroke = null;
  const radius = () => c.brush_radius * size;
  const painted = () => { let n = 0; for (const v of mask) n += v; return n; };
  const cellAt = (x, y) => {
    const s = grid.cell_size; const [gx, gy] = grid.origin;
    const cc = Math.round((x - gx) / s); const r = Math.round((y - gy) / s);
    return r >= 0 && r < rows && cc >= 0 && cc < cols ? mask[r * cols + cc] : 0;
  };
  canvas.setAttribute("aria-label", "The robot's table as in the videos, to paint where the robot can reach. Arrow keys move the brush, Space or Enter paints (or erases with the eraser) under it, Shift with an arrow paints while moving.");
  keysHelp.textContent = "With the keyboard: Tab to the table, move the brush with the arrow keys and press Space or Enter to paint under it (hold Shift while pressing an arrow to paint as you move). The Brush and Eraser buttons switch between painting and erasing.";
  const apply = (ax, ay, bx, by, value, rad) => {
    const s = grid.cell_size; const [gx, gy] = grid.origin;
    const c0 = Math.max(0, Math.floor((Math.min(ax, bx) - rad - gx) / s));
    const c1 = Math.min(cols - 1, Math.ceil((Math.max(ax, bx) + rad - gx) / s));
    const r0 = Math.max(0, Math.floor((Math.min(ay, by) - rad - gy) / s));
    const r1 = Math.min(rows - 1, Math.ceil((Math.max(ay, by) + rad - gy) / s));
    for (let r = r0; r <= r1; r += 1) {
      for (let cc = c0; cc <= c1; cc += 1) {
        if (segmentDistance(gx + cc * s, gy + r * s, ax, ay, bx, by) <= rad) mask[r * cols + cc] = value;
      }
    }
  };
  const draw = () => {
    drawTable(view, grid);
    drawGridLines(view, grid, grid.shape[0] > 30 ? 2 : 1);
    view.ctx.fillStyle = "rgba(47, 111, 222, 0.5)";
    fillCells(view, grid, (r, cc) => mask[r * cols + cc]);
    const shown = cursor || (document.activeElement === canvas ? keyCursor : null);
    if (shown) {
      view.circle(shown[0], shown[1], radius());
      view.ctx.strokeStyle = tool === "paint" ? "#1d4a9e" : "#c0392b"; view.ctx.lineWidth = 1.5; view.ctx.stroke();
      const [px, py] = view.toPx(shown[0], shown[1]);
      if (!cursor) drawFocusRing(view, px, py, Math.max(6, radius() * view.pxPerMetre(...shown) + 4));
    }
    const n = painted();
    counter.textContent = n ? `${n} cells painted.` : "Nothing painted yet.";
  };
  const describeCursor = () => `Brush ${describeFromBase(view, c.arm, keyCursor[0], keyCursor[1])}, ${cellAt(...keyCursor) ? "painted" : "not painted"}. ${painted()} cells painted.`;
  const extendStroke = (st, x, y) => {
    const [lx, ly] = st.points[st.points.length - 1];
    apply(lx, ly, x, y, st.tool === "paint" ? 1 : 0, st.radius);
    st.points.push([r5(x), r5(y)]);
  };
  const begin = (x, y) => {
    stroke = { tool, radius: r5(radius()), points: [[r5(x), r5(y)]], t_ms: Math.round(performance.now() - t0) };
    strokes.push(stroke);
    apply(x, y, x, y, tool === "paint" ? 1 : 0, radius());
  };
  canvas.addEventListener("pointerdown", (e) => {
    canvas.setPointerCapture(e.pointerId);
    const [x, y] = view.eventToPlane(e);
    begin(x, y); cursor = [x, y]; draw();
  });
  canvas.addEventListener("pointermove", (e) => {
    const [x, y] = view.eventToPlane(e);
    cursor = [x, y];
    if (stroke) {
      const [lx, ly] = stroke.points[stroke.points.length - 1];
      if (Math.hypot(x - lx, y - ly) >= 0.5 * grid.cell_size) {
        apply(lx, ly, x, y, stroke.tool === "paint" ? 1 : 0, stroke.radius);
        stroke.points.push([r5(x), r5(y)]);
        if (stroke.points.length >= MAX_STROKE_POINTS) begin(x, y);
      }
    }
    draw();
  });
  canvas.addEventListener("keydown", (e) => {
    const dir = arrowDirection(e.key);
    if (dir) {
      e.preventDefault();
      // One cell of the grid per press, in the direction of the arrow on the screen.
      const step = grid.cell_size * view.pxPerMetre(...keyCursor);
      const [px, py] = view.toPx(...keyCursor);
      const [nx, ny] = view.toPlane(px + dir[0] * step, py + dir[1] * step);
      const pad = 0.5 * grid.cell_size;
      const next = [Math.max(ex0 - pad, Math.min(ex1 + pad, nx)), Math.max(ey0 - pad, Math.min(ey1 + pad, ny))];
      if (e.shiftKey) {
        if (!keyStroke || keyStroke.tool !== tool || keyStroke.points.length >= MAX_STROKE_POINTS) { begin(...keyCursor); keyStroke = stroke; stroke = null; }
        extendStroke(keyStroke, next[0], next[1]);
      } else {
        keyStroke = null;
      }
      keyCursor = next;
      draw();
      if (e.shiftKey) changed();
      live.say(describeCursor());
    } else if (e.key === " " || e.key === "Enter") {
      e.preventDefault();
      begin(...keyCursor); keyStroke = stroke; stroke = null;
      draw();
      changed();
      live.say(`${tool === "paint" ? "Painted" : "Erased"} under the brush. ${describeCursor()}`);
    }
  });
  canvas.addEventListener("keyup", (e) => { if (e.key === "Shift") keyStroke = null; });
  canvas.addEventListener("focus", () => { draw(); live.say(describeCursor()); });
  canvas.addEventListener("blur", () => { keyStroke = null; draw(); });
  const end = () => { if (stroke) changed(); stroke = null; };
  canvas.addEventListener("pointerup", end);
  canvas.addEventListener("pointercancel", end);
  canvas.addEventListener("pointerleave", () => { cursor = null; draw(); });
  const toolButtons = [["paint", "Brush"], ["erase", "Eraser"]].map(([value, label]) => {
    const b = h("button", { type: "button", class: "toggle", "aria-pressed": String(value === tool), "data-tool": value }, label);
    b.addEventListener("click", () => { tool = value; toolButtons.forEach((x) => x.setAttribute("aria-pressed", String(x.dataset.tool === tool))); });
    return b;
  });
  const sizeButtons = [[1, "Small"], [2, "Medium"], [4, "Large"]].map(([value, label]) => {
    const b = h("button", { type: "button", class: "toggle", "aria-pressed": String(value === size), "data-size": value }, label);
    b.addEventListener("click", () => { size = value; sizeButtons.forEach((x) => x.setAttribute("aria-pressed", String(Number(x.dataset.size) === size))); });
    return b;
  });
  side.append(
    h("div", { class: "tools", role: "group", "aria-labelledby": "tool-label" }, h("span", { class: "tools-label", id: "tool-label" }, "Tool"), toolButtons),
    h("div", { class: "tools", role: "group", "aria-labelledby": "size-label" }, h("span", { class: "tools-label", id: "size-label" }, "Brush size"), sizeButtons),
    h("ul", { class: "legend", id: "legend" }, h("li", {}, h("span", { class: "swatch", style: "background:rgba(47,111,222,0.5)" }), "the robot can reach here")),
    counter,
    keysHelp,
  );
  const answer = () => {
    const out = [];
    for (let r = 0; r < rows; r += 1) {
      let row = "";
      for (let cc = 0; cc < cols; cc += 1) row += mask[r * cols + cc] ? "1" : "0";
      out.push(row);
    }
    return { mask: out, strokes };
  };
  return { draw, answer };
}

// The canvas over the table and its side column (tools, legend, counter, keyboard help), sized
// to leave room for `texts` above it. Returns { stage, side, live, answer() }: `stage` and
// `side` go on the page, `live.el` too (what a screen reader hears of the canvas). `start` is
// an answer to start from (or null); `onChange(answer)` is called after each change.
export function markingWidget(c, texts, { start = null, onChange = null } = {}) {
  const canvas = h("canvas", { class: "plane-canvas", id: "plane", tabindex: 0, role: "application" });
  const [maxW, maxH] = fitCanvas(720, 540, texts);
  const view = makeView(canvas, c.view, maxW, maxH, c.view_up);
  const counter = h("p", { class: "muted", id: "counter" });
  const side = h("div", { class: "plane-side" });
  const live = liveRegion();
  const keysHelp = h("p", { class: "small muted", id: "keys-help" });
  const mode = c.mode === "query_points" ? queryPoints : drawing;
  let answer = null;
  const changed = () => { if (onChange) onChange(answer()); };
  const made = mode(c, view, canvas, side, counter, keysHelp, live, start, changed);
  const { draw } = made;
  answer = made.answer;
  view.redraw = () => draw();
  draw();
  return { stage: view.stage, side, live, answer };
}

const isEmpty = (a) => (a.points ? a.points.length === 0 : !a.mask.some((r) => r.includes("1")));

const textOf = (t) => (typeof t === "string" ? t : t.map((x) => (typeof x === "string" ? x : x.textContent)).join(""));

// A whole card that asks for an estimate: `title`, `texts` (a paragraph is a string, or a
// list of strings and elements, such as a link back), the widget and its button (`button`,
// id `id`). `submit(answer, error)` sends it; an empty answer is first questioned once, as
// the participant may not have meant it. `draft` (lib/drafts.js) keeps the marks until they
// are sent; without a draft the widget starts from `start` (an answer, or null).
export function markingCard({ title, texts, content, button = "Continue", id = "continue", submit, draft = null, start = null }) {
  const saved = draft ? draft.read() : null;
  // An earlier answer to start from gives its marks, not its strokes: the strokes sent are this
  // answer's own edits (a draft's are: it is this answer's).
  const from = saved || (start && (start.strokes ? { ...start, strokes: [] } : start));
  const widget = markingWidget(content, texts.map(textOf), {
    start: from,
    onChange: draft ? (a) => draft.save(a) : null,
  });
  const error = errorLine();
  const go = h("button", { class: "primary", type: "button", id }, button);
  let confirmedEmpty = false;
  go.addEventListener("click", busy(go, async () => {
    const a = widget.answer();
    if (isEmpty(a) && !confirmedEmpty) {
      confirmedEmpty = true;
      return error.show(`You have not marked anything. If you think the robot can reach nowhere on this table, press ${button} again.`);
    }
    await submit(a, error);
  }));
  return h(
    "div",
    { class: "card" },
    h("h1", {}, title),
    ...paragraphs(texts),
    h("div", { class: "plane-wrap" }, widget.stage, h("div", { class: "plane-side-wrap" }, widget.side, error.el, actions(go))),
    widget.live.el,
  );
}
