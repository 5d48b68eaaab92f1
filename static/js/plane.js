// A top-down view of the study plane on a canvas: plane metres (x right, y up) to pixels.

export function makeView(canvas, bounds, maxWidth = 720, maxHeight = 560) {
  const [x0, x1, y0, y1] = bounds;
  const scale = Math.min(maxWidth / (x1 - x0), maxHeight / (y1 - y0));
  const width = Math.round((x1 - x0) * scale);
  const height = Math.round((y1 - y0) * scale);
  const dpr = window.devicePixelRatio || 1;
  canvas.width = Math.round(width * dpr);
  canvas.height = Math.round(height * dpr);
  canvas.style.width = `${width}px`;
  canvas.style.height = `${height}px`;
  const ctx = canvas.getContext("2d");
  ctx.setTransform(dpr, 0, 0, dpr, 0, 0);
  return {
    ctx,
    scale,
    width,
    height,
    toPx: (x, y) => [(x - x0) * scale, (y1 - y) * scale],
    toPlane: (px, py) => [x0 + px / scale, y1 - py / scale],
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
  const [ax, ay] = view.toPx(x0, y1);
  const [bx, by] = view.toPx(x1, y0);
  ctx.fillStyle = "#fdfcf9";
  ctx.fillRect(ax, ay, bx - ax, by - ay);
  ctx.strokeStyle = "#d8d2c4";
  ctx.lineWidth = 1;
  ctx.strokeRect(ax + 0.5, ay + 0.5, bx - ax - 1, by - ay - 1);
}

export function drawGridLines(view, grid, every = 1) {
  const { ctx } = view;
  const [rows, cols] = grid.shape;
  const s = grid.cell_size;
  const [gx, gy] = grid.origin;
  ctx.strokeStyle = "rgba(120, 110, 90, 0.12)";
  ctx.lineWidth = 1;
  ctx.beginPath();
  for (let c = 0; c <= cols; c += every) {
    const [px, top] = view.toPx(gx + (c - 0.5) * s, gy + (rows - 0.5) * s);
    const [, bottom] = view.toPx(0, gy - 0.5 * s);
    ctx.moveTo(Math.round(px) + 0.5, top); ctx.lineTo(Math.round(px) + 0.5, bottom);
  }
  for (let r = 0; r <= rows; r += every) {
    const [left, py] = view.toPx(gx - 0.5 * s, gy + (r - 0.5) * s);
    const [right] = view.toPx(gx + (cols - 0.5) * s, 0);
    ctx.moveTo(left, Math.round(py) + 0.5); ctx.lineTo(right, Math.round(py) + 0.5);
  }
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
