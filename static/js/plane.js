// A top-down view of the study plane on a canvas, plane metres to pixels. `up` is the plane
// axis drawn up the screen (the server sends the demonstration camera's), so this view is
// turned like the videos: [0, 1] draws x right and y up; [-1, 0] draws -x up and +y right.

export function makeView(canvas, bounds, maxWidth = 720, maxHeight = 560, up = [0, 1]) {
  const [ux, uy] = up;
  const [rx, ry] = [uy, -ux]; // right of the screen: up turned a quarter clockwise
  const toScreen = (x, y) => [x * rx + y * ry, x * ux + y * uy];
  const [x0, x1, y0, y1] = bounds;
  const corners = [[x0, y0], [x0, y1], [x1, y0], [x1, y1]].map(([x, y]) => toScreen(x, y));
  const sx0 = Math.min(...corners.map((p) => p[0])); const sx1 = Math.max(...corners.map((p) => p[0]));
  const sy0 = Math.min(...corners.map((p) => p[1])); const sy1 = Math.max(...corners.map((p) => p[1]));
  const scale = Math.min(maxWidth / (sx1 - sx0), maxHeight / (sy1 - sy0));
  const width = Math.round((sx1 - sx0) * scale);
  const height = Math.round((sy1 - sy0) * scale);
  const dpr = window.devicePixelRatio || 1;
  canvas.width = Math.round(width * dpr);
  canvas.height = Math.round(height * dpr);
  canvas.style.width = `${width}px`;
  canvas.style.height = `${height}px`;
  const ctx = canvas.getContext("2d");
  ctx.setTransform(dpr, 0, 0, dpr, 0, 0);
  const toPx = (x, y) => {
    const [sx, sy] = toScreen(x, y);
    return [(sx - sx0) * scale, (sy1 - sy) * scale];
  };
  return {
    ctx,
    scale,
    width,
    height,
    toPx,
    toPlane: (px, py) => {
      const sx = sx0 + px / scale; const sy = sy1 - py / scale;
      return [sx * rx + sy * ux, sx * ry + sy * uy];
    },
    // The pixel rectangle [left, top, width, height] of the plane rectangle with corners a, b.
    rectPx(xa, ya, xb, yb) {
      const [ax, ay] = toPx(xa, ya); const [bx, by] = toPx(xb, yb);
      return [Math.min(ax, bx), Math.min(ay, by), Math.abs(bx - ax), Math.abs(by - ay)];
    },
    eventToPlane(event) {
      const r = canvas.getBoundingClientRect();
      return this.toPlane((event.clientX - r.left) * (width / r.width), (event.clientY - r.top) * (height / r.height));
    },
  };
}

// The view's bounds: the grid and the arm, with a margin.
export function viewBounds(grid, arm, margin = 0.06) {
  let [x0, x1, y0, y1] = grid.extent;
  for (const [x, y] of arm) {
    x0 = Math.min(x0, x); x1 = Math.max(x1, x); y0 = Math.min(y0, y); y1 = Math.max(y1, y);
  }
  const m = margin * Math.max(x1 - x0, y1 - y0);
  return [x0 - m, x1 + m, y0 - m, y1 + m];
}

export function drawTable(view, grid) {
  const { ctx } = view;
  ctx.fillStyle = "#f7f4ee";
  ctx.fillRect(0, 0, view.width, view.height);
  const [x0, x1, y0, y1] = grid.extent;
  const [left, top, w, hgt] = view.rectPx(x0, y0, x1, y1);
  ctx.fillStyle = "#fdfcf9";
  ctx.fillRect(left, top, w, hgt);
  ctx.strokeStyle = "#d8d2c4";
  ctx.lineWidth = 1;
  ctx.strokeRect(left + 0.5, top + 0.5, w - 1, hgt - 1);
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
    // snap to the pixel grid so hairlines stay crisp
    ctx.moveTo(Math.round(p0) + 0.5, Math.round(q0) + 0.5); ctx.lineTo(Math.round(p1) + 0.5, Math.round(q1) + 0.5);
  };
  ctx.strokeStyle = "rgba(120, 110, 90, 0.12)";
  ctx.lineWidth = 1;
  ctx.beginPath();
  for (let c = 0; c <= cols; c += every) line(xa + c * s, ya, xa + c * s, yb);
  for (let r = 0; r <= rows; r += every) line(xa, ya + r * s, xb, ya + r * s);
  ctx.stroke();
}

// The robot at rest: a base disc at its first joint and the arm's links.
export function drawArm(view, arm) {
  const { ctx } = view;
  if (!arm.length) return;
  const pts = arm.map(([x, y]) => view.toPx(x, y));
  const [bx, by] = pts[0];
  ctx.fillStyle = "#8a919c";
  ctx.beginPath(); ctx.arc(bx, by, 16, 0, 2 * Math.PI); ctx.fill();
  ctx.strokeStyle = "rgba(90, 97, 110, 0.55)";
  ctx.lineWidth = 7; ctx.lineCap = "round"; ctx.lineJoin = "round";
  ctx.beginPath(); ctx.moveTo(bx, by);
  for (const [x, y] of pts.slice(1)) ctx.lineTo(x, y);
  ctx.stroke();
  ctx.fillStyle = "rgba(90, 97, 110, 0.8)";
  for (const [x, y] of pts.slice(1)) { ctx.beginPath(); ctx.arc(x, y, 4.5, 0, 2 * Math.PI); ctx.fill(); }
  ctx.fillStyle = "#4a505b";
  ctx.font = "600 12px system-ui, sans-serif";
  ctx.textAlign = "center";
  ctx.fillText("robot base", bx, by + 30);
}

// A scale bar of a round length in the bottom-left corner.
export function drawScale(view) {
  const { ctx } = view;
  const metres = [0.01, 0.02, 0.05, 0.1, 0.2, 0.5, 1].find((m) => m * view.scale >= 60) || 1;
  const px = metres * view.scale;
  const x = 14; const y = view.height - 14;
  ctx.strokeStyle = "#5b6475"; ctx.lineWidth = 2;
  ctx.beginPath(); ctx.moveTo(x, y - 5); ctx.lineTo(x, y); ctx.lineTo(x + px, y); ctx.lineTo(x + px, y - 5); ctx.stroke();
  ctx.fillStyle = "#5b6475"; ctx.font = "12px system-ui, sans-serif"; ctx.textAlign = "left";
  ctx.fillText(metres >= 1 ? `${metres} m` : `${Math.round(metres * 100)} cm`, x + px + 6, y);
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
  const h = Math.max(260, Math.min(maxHeight, Math.floor(window.innerHeight - reserve)));
  return [w, h];
}

// Where plane point (x, y) is on the screen from the robot's base, in words (for screen readers).
export function describeFromBase(view, arm, x, y) {
  if (!arm.length) return "";
  const [bx, by] = view.toPx(arm[0][0], arm[0][1]);
  const [px, py] = view.toPx(x, y);
  const cm = (d) => Math.round((100 * Math.abs(d)) / view.scale);
  const dx = px - bx; const dy = py - by;
  const across = cm(dx) === 0 ? "" : `${cm(dx)} cm ${dx > 0 ? "right" : "left"}`;
  const along = cm(dy) === 0 ? "" : `${cm(dy)} cm ${dy < 0 ? "up" : "down"}`;
  const parts = [across, along].filter(Boolean);
  return parts.length ? `${parts.join(" and ")} of the robot base` : "at the robot base";
}
