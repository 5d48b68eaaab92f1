// Where can the robot reach? Click query points, or paint the region on the grid.
import { h, paragraphs, actions, errorLine, busy } from "../lib/dom.js";
import { makeView, viewBounds, drawTable, drawGridLines, drawArm, drawScale } from "../plane.js";
import { send } from "../ui.js";

const r5 = (v) => Math.round(v * 1e5) / 1e5;
const MAX_STROKE_POINTS = 1500;

function segmentDistance(px, py, ax, ay, bx, by) {
  const dx = bx - ax; const dy = by - ay;
  const len2 = dx * dx + dy * dy;
  const t = len2 > 0 ? Math.max(0, Math.min(1, ((px - ax) * dx + (py - ay) * dy) / len2)) : 0;
  const qx = ax + t * dx - px; const qy = ay + t * dy - py;
  return Math.sqrt(qx * qx + qy * qy);
}

export const wide = true;

export function render(page, ctx) {
  const c = page.content;
  const grid = c.grid;
  const canvas = h("canvas", { class: "plane-canvas", id: "plane" });
  const view = makeView(canvas, viewBounds(grid, c.arm), 720, 540, c.view_up);
  const error = errorLine();
  const counter = h("p", { class: "muted", id: "counter" });
  const side = h("div", { class: "plane-side" });
  let draw;
  let answer;

  if (c.mode === "query_points") {
    const selected = new Set();
    let hover = null;
    const pick = (event) => {
      const [x, y] = view.eventToPlane(event);
      let best = null; let bestD = 16 / view.scale;
      for (const q of c.query_points) {
        const d = Math.hypot(q.x - x, q.y - y);
        if (d < bestD) { best = q; bestD = d; }
      }
      return best;
    };
    draw = () => {
      drawTable(view, grid);
      drawArm(view, c.arm);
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
      }
      drawScale(view);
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
      draw();
    });
    side.append(
      h("ul", { class: "legend" },
        h("li", {}, h("span", { class: "swatch", style: "background:#2f6fde;border-radius:50%" }), "the robot can reach this point"),
        h("li", {}, h("span", { class: "swatch", style: "background:#fff;border-radius:50%" }), "the robot cannot reach it")),
      counter,
    );
    answer = () => ({ points: [...selected] });
  } else {
    const [rows, cols] = grid.shape;
    const mask = new Uint8Array(rows * cols);
    const strokes = [];
    const t0 = performance.now();
    let tool = "paint";
    let size = 2;
    let stroke = null;
    let cursor = null;
    const radius = () => c.brush_radius * size;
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
    draw = () => {
      drawTable(view, grid);
      drawGridLines(view, grid, grid.shape[0] > 30 ? 2 : 1);
      const s = grid.cell_size; const [gx, gy] = grid.origin;
      view.ctx.fillStyle = "rgba(47, 111, 222, 0.45)";
      for (let r = 0; r < rows; r += 1) {
        for (let cc = 0; cc < cols; cc += 1) {
          if (!mask[r * cols + cc]) continue;
          const [px, py, w, hgt] = view.rectPx(gx + (cc - 0.5) * s, gy + (r - 0.5) * s, gx + (cc + 0.5) * s, gy + (r + 0.5) * s);
          view.ctx.fillRect(px, py, w + 0.5, hgt + 0.5);
        }
      }
      drawArm(view, c.arm);
      if (cursor) {
        const [px, py] = view.toPx(cursor[0], cursor[1]);
        view.ctx.beginPath(); view.ctx.arc(px, py, radius() * view.scale, 0, 2 * Math.PI);
        view.ctx.strokeStyle = tool === "paint" ? "#1d4a9e" : "#c0392b"; view.ctx.lineWidth = 1.5; view.ctx.stroke();
      }
      drawScale(view);
      let n = 0; for (const v of mask) n += v;
      counter.textContent = n ? `${n} cells painted.` : "Nothing painted yet.";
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
    const end = () => { stroke = null; };
    canvas.addEventListener("pointerup", end);
    canvas.addEventListener("pointercancel", end);
    canvas.addEventListener("pointerleave", () => { cursor = null; draw(); });
    const toolButtons = [["paint", "Brush"], ["erase", "Eraser"]].map(([value, label]) => {
      const b = h("button", { type: "button", class: "toggle", "aria-pressed": value === tool, "data-tool": value }, label);
      b.addEventListener("click", () => { tool = value; toolButtons.forEach((x) => x.setAttribute("aria-pressed", x.dataset.tool === tool)); });
      return b;
    });
    const sizeButtons = [[1, "Small"], [2, "Medium"], [4, "Large"]].map(([value, label]) => {
      const b = h("button", { type: "button", class: "toggle", "aria-pressed": value === size, "data-size": value }, label);
      b.addEventListener("click", () => { size = value; sizeButtons.forEach((x) => x.setAttribute("aria-pressed", Number(x.dataset.size) === size)); });
      return b;
    });
    side.append(
      h("h2", { style: "margin-top:0" }, "Tool"), h("div", { class: "tools" }, toolButtons),
      h("h2", {}, "Brush size"), h("div", { class: "tools" }, sizeButtons),
      h("ul", { class: "legend" }, h("li", {}, h("span", { class: "swatch", style: "background:rgba(47,111,222,0.45)" }), "the robot can reach here")),
      counter,
    );
    answer = () => {
      const out = [];
      for (let r = 0; r < rows; r += 1) {
        let row = "";
        for (let cc = 0; cc < cols; cc += 1) row += mask[r * cols + cc] ? "1" : "0";
        out.push(row);
      }
      return { mask: out, strokes };
    };
  }

  const go = h("button", { class: "primary", type: "button", id: "continue" }, "Continue");
  let confirmedEmpty = false;
  go.addEventListener("click", busy(go, async () => {
    const a = answer();
    const empty = a.points ? a.points.length === 0 : !a.mask.some((r) => r.includes("1"));
    if (empty && !confirmedEmpty) {
      confirmedEmpty = true;
      return error.show("You have not marked anything. If you think the robot can reach nowhere on this table, press Continue again.");
    }
    await send(ctx, a, error);
  }));
  draw();
  return h(
    "div",
    { class: "card" },
    h("h1", {}, `Where can ${page.robot.name} reach?`),
    ...paragraphs(c.paragraphs),
    h("div", { class: "plane-wrap" }, canvas, side),
    error.el,
    actions(go),
  );
}
