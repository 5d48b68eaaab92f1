// The study plane as the demonstrations' camera sees it, on a canvas over the robot's still.
//
// The server sends `view`: the still (a recording of the robot at rest that the demonstration
// player draws, from the demonstrations' camera) and the homography from plane metres (x, y) to
// that camera's normalised screen coordinates, read from the same still. The canvas on top
// draws and picks through it, so a cell is where the participant saw that part of the table in
// the motions, and every answer stays in plane coordinates on the server's grid.
import { h } from "./lib/dom.js";
import { loadPlayer } from "/static/viewer/player.js";

function invert3(m) {
  const [[a, b, c], [d, e, f], [g, hh, i]] = m;
  const A = e * i - f * hh; const B = -(d * i - f * g); const C = d * hh - e * g;
  const det = a * A + b * B + c * C;
  return [
    [A / det, -(b * i - c * hh) / det, (b * f - c * e) / det],
    [B / det, (a * i - c * g) / det, -(a * f - c * d) / det],
    [C / det, -(a * hh - b * g) / det, (a * e - b * d) / det],
  ];
}

const apply3 = (m, x, y) => [0, 1, 2].map((r) => m[r][0] * x + m[r][1] * y + m[r][2]);

// A view of `plane` (the page content's `view`) on `canvas`, at most maxWidth x maxHeight CSS
// px at the camera's aspect. `up` is the plane axis up the screen (content.view_up), for words.
// `view.stage` is the element to put on the page: the still under the canvas.
export function makeView(canvas, plane, maxWidth, maxHeight, up = [0, 1]) {
  const aspect = plane.aspect;
  const width = Math.round(Math.min(maxWidth, maxHeight * aspect));
  const height = Math.round(width / aspect);
  const dpr = window.devicePixelRatio || 1;
  canvas.width = Math.round(width * dpr);
  canvas.height = Math.round(height * dpr);
  canvas.style.cssText = "position:absolute;inset:0;width:100%;height:100%;background:transparent;border:0;border-radius:0";
  const ctx = canvas.getContext("2d");
  ctx.setTransform(dpr, 0, 0, dpr, 0, 0);
  // The player fits a view narrower than the camera's by widening its field of view (and a
  // wider one by its aspect); the same fit here keeps the canvas on the picture.
  const a = width / height;
  const [fx, fy] = a >= aspect ? [aspect / a, 1] : [1, a / aspect];
  const H = plane.homography;
  const Hinv = invert3(H);
  const toPx = (x, y) => {
    const [X, Y, W] = apply3(H, x, y);
    return [((fx * X) / W + 1) * 0.5 * width, (1 - (fy * Y) / W) * 0.5 * height];
  };
  const toPlane = (px, py) => {
    const nx = ((2 * px) / width - 1) / fx; const ny = (1 - (2 * py) / height) / fy;
    const [X, Y, W] = apply3(Hinv, nx, ny);
    return [X / W, Y / W];
  };
  const still = h("div", { class: "plane-still", "aria-hidden": "true", style: "position:absolute;inset:0" });
  const stage = h("div", {
    class: "plane-stage",
    style: `position:relative;flex:none;width:${width}px;height:${height}px;background:#f3f4f6;border:1px solid #d6d9df;border-radius:6px;box-sizing:content-box`,
  }, still, canvas);
  const view = {
    ctx,
    width,
    height,
    stage,
    up,
    toPx,
    toPlane,
    stillFailed: false,
    redraw: () => {},
    // Pixels per metre of the plane around (x, y): perspective makes it vary over the table.
    pxPerMetre(x, y, d = 0.01) {
      const [px, py] = toPx(x, y);
      const [ax, ay] = toPx(x + d, y); const [bx, by] = toPx(x, y + d);
      return (Math.hypot(ax - px, ay - py) + Math.hypot(bx - px, by - py)) / (2 * d);
    },
    // Trace the plane polygon `points` ([[x, y], ...]) as a closed path on the canvas.
    path(points) {
      ctx.beginPath();
      points.forEach(([x, y], i) => { const [px, py] = toPx(x, y); if (i) ctx.lineTo(px, py); else ctx.moveTo(px, py); });
      ctx.closePath();
    },
    // Trace the plane circle of `radius` m around (x, y): an ellipse on the screen.
    circle(x, y, radius, n = 48) {
      this.path(Array.from({ length: n }, (_, k) => [x + radius * Math.cos((2 * Math.PI * k) / n), y + radius * Math.sin((2 * Math.PI * k) / n)]));
    },
    eventToPlane(event) {
      const r = canvas.getBoundingClientRect();
      return toPlane((event.clientX - r.left) * (width / r.width), (event.clientY - r.top) * (height / r.height));
    },
    eventToPx(event) {
      const r = canvas.getBoundingClientRect();
      return [(event.clientX - r.left) * (width / r.width), (event.clientY - r.top) * (height / r.height)];
    },
  };
  // Drawn once it is on the page (the player needs the stage's size).
  requestAnimationFrame(() => {
    loadPlayer(still, plane.still_url).catch(() => { view.stillFailed = true; view.redraw(); });
  });
  return view;
}

// The table: the still shows it; without WebGL, the grid's extent in its place.
export function drawTable(view, grid) {
  const { ctx } = view;
  ctx.clearRect(0, 0, view.width, view.height);
  if (!view.stillFailed) return;
  const [x0, x1, y0, y1] = grid.extent;
  view.path([[x0, y0], [x1, y0], [x1, y1], [x0, y1]]);
  ctx.fillStyle = "#fdfcf9"; ctx.fill();
  ctx.strokeStyle = "#a0a0a0"; ctx.lineWidth = 1; ctx.stroke();
}

export function drawGridLines(view, grid, every = 1) {
  const { ctx } = view;
  const [rows, cols] = grid.shape;
  const s = grid.cell_size;
  const [gx, gy] = grid.origin;
  const [xa, xb] = [gx - 0.5 * s, gx + (cols - 0.5) * s];
  const [ya, yb] = [gy - 0.5 * s, gy + (rows - 0.5) * s];
  const line = (x0, y0, x1, y1) => {
    const [p0, q0] = view.toPx(x0, y0); const [p1, q1] = view.toPx(x1, y1);
    ctx.moveTo(p0, q0); ctx.lineTo(p1, q1);
  };
  ctx.strokeStyle = "rgba(90, 80, 60, 0.16)";
  ctx.lineWidth = 1;
  ctx.beginPath();
  for (let c = 0; c <= cols; c += every) line(xa + c * s, ya, xa + c * s, yb);
  for (let r = 0; r <= rows; r += every) line(xa, ya + r * s, xb, ya + r * s);
  ctx.stroke();
}

// Fill the grid cells where on(r, c) holds (their squares on the plane, as the camera sees
// them), as one path: neighbouring cells share edges without seams or doubled paint.
export function fillCells(view, grid, on) {
  const { ctx } = view;
  const [rows, cols] = grid.shape;
  const s = grid.cell_size; const [gx, gy] = grid.origin; const e = 0.5 * s;
  ctx.beginPath();
  for (let r = 0; r < rows; r += 1) {
    for (let c = 0; c < cols; c += 1) {
      if (!on(r, c)) continue;
      const x = gx + c * s; const y = gy + r * s;
      [[x - e, y - e], [x + e, y - e], [x + e, y + e], [x - e, y + e]].forEach(([px, py], k) => {
        const [u, v] = view.toPx(px, py);
        if (k) ctx.lineTo(u, v); else ctx.moveTo(u, v);
      });
      ctx.closePath();
    }
  }
  ctx.fill("nonzero");
}

// Arrow-key navigation over things drawn on a canvas: of `items` (each with pixel coordinates
// px, py), the nearest one lying in the arrow's direction from `from`, or null. Sideways
// distance counts double, so a point straight ahead wins over a closer one off to the side.
const ARROWS = { ArrowLeft: [-1, 0], ArrowRight: [1, 0], ArrowUp: [0, -1], ArrowDown: [0, 1] };

export function arrowDirection(key) {
  return Object.hasOwn(ARROWS, key) ? ARROWS[key] : null;
}

export function nextInDirection(items, from, key) {
  const dir = arrowDirection(key);
  if (!dir) return null;
  let best = null; let bestScore = Infinity;
  for (const item of items) {
    if (item === from) continue;
    const dx = item.px - from.px; const dy = item.py - from.py;
    const ahead = dx * dir[0] + dy * dir[1];
    if (ahead <= 0.5) continue;
    const score = ahead + 2 * Math.abs(dx * dir[1] - dy * dir[0]);
    if (score < bestScore) { best = item; bestScore = score; }
  }
  return best;
}

// A keyboard focus ring on the canvas around pixel (px, py).
export function drawFocusRing(view, px, py, radius) {
  const { ctx } = view;
  ctx.save();
  ctx.strokeStyle = "#1f2430"; ctx.lineWidth = 2; ctx.setLineDash([4, 3]);
  ctx.beginPath(); ctx.arc(px, py, radius, 0, 2 * Math.PI); ctx.stroke();
  ctx.restore();
}

// The largest canvas (CSS px, at most maxWidth x maxHeight) that leaves room on the screen for
// the top bar, the page's heading, its paragraphs `texts` above the canvas (their lines
// estimated from their length at the page's width) and the side column beside it, so nothing
// needs scrolling on a 1024 x 640 window.
export function fitCanvas(maxWidth, maxHeight, texts = []) {
  const compact = window.innerHeight <= 780; // the style sheet's tighter spacing
  const lineHeight = compact ? 23.2 : 26.4;
  const charsPerLine = Math.max(40, (Math.min(window.innerWidth, 1080) - 130) / (compact ? 8.3 : 8.8));
  const lines = texts.reduce((n, t) => n + Math.ceil(t.length / charsPerLine), 0);
  const reserve = (compact ? 145 : 200) + lines * lineHeight + texts.length * (compact ? 9 : 15);
  const w = Math.max(360, Math.min(maxWidth, window.innerWidth - 460));
  const h = Math.max(240, Math.min(maxHeight, Math.floor(window.innerHeight - reserve)));
  return [w, h];
}

// Where plane point (x, y) is from the robot's base, in words (for screen readers): along the
// plane axes that run right and up the screen.
export function describeFromBase(view, arm, x, y) {
  if (!arm.length) return "";
  const [ux, uy] = view.up; const [rx, ry] = [uy, -ux];
  const dx = x - arm[0][0]; const dy = y - arm[0][1];
  const cm = (d) => Math.round(100 * Math.abs(d));
  const right = dx * rx + dy * ry; const upward = dx * ux + dy * uy;
  const across = cm(right) === 0 ? "" : `${cm(right)} cm ${right > 0 ? "right" : "left"}`;
  const along = cm(upward) === 0 ? "" : `${cm(upward)} cm ${upward > 0 ? "up" : "down"}`;
  const parts = [across, along].filter(Boolean);
  return parts.length ? `${parts.join(" and ")} of the robot base` : "at the robot base";
}
