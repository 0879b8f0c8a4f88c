// The map canvas: draws the scene dict of varauto.rendering.scene.map_scene (the same dict
// the matplotlib renderer draws) and the live frame on top of it.

const COLORS = {
  free: [250, 251, 252], occupied: [55, 71, 79], margin: [207, 216, 220],
  via: "#37474f", start: "#2e7d32", goal: "#c49000", robot: "#ef6c00", steering: "#8e24aa",
  path: "#1769aa", trail: "rgba(239,108,0,0.55)", policy: "rgba(0,121,107,0.75)",
  route: "#d81b60", zoneOn: "rgba(229,57,53,0.30)", zoneLine: "#e53935",
};

export function decodeMask(encoded, rows, cols) {
  const out = new Uint8Array(rows * cols);
  let k = 0;
  encoded.runs.forEach((run, i) => {
    if (i % 2 === 1) out.fill(1, k, k + run);
    k += run;
  });
  return out;
}

export class MapView {
  constructor(canvas) {
    this.canvas = canvas;
    this.ctx = canvas.getContext("2d");
    this.scene = null;
    this.frame = null;
    this.trail = [];
    this.field = null;
    this.showPolicy = true;
    this.hover = null;
    new ResizeObserver(() => this.resize()).observe(canvas);
  }

  setScene(scene) {
    this.scene = scene;
    const { rows, cols } = scene.size;
    const occ = decodeMask(scene.occupancy, rows, cols);
    const margin = decodeMask(scene.margin, rows, cols);
    const img = new ImageData(cols, rows);
    for (let i = 0; i < rows * cols; i++) {
      const c = occ[i] ? COLORS.occupied : margin[i] ? COLORS.margin : COLORS.free;
      img.data.set([c[0], c[1], c[2], 255], 4 * i);
    }
    this.mapImage = document.createElement("canvas");
    this.mapImage.width = cols;
    this.mapImage.height = rows;
    this.mapImage.getContext("2d").putImageData(img, 0, 0);
    this.vias = Object.fromEntries(scene.via_points.map((v) => [v.name, v]));
    this.resize();
  }

  setField(field) {
    this.field = field;
    this.fieldImage = null;
    if (!field || field.min_positive === null) return;
    const values = field.values;
    const rows = values.length, cols = values[0].length;
    const lo = Math.log10(field.min_positive), hi = Math.log10(field.max);
    const img = new ImageData(cols, rows);
    for (let r = 0; r < rows; r++) {
      for (let c = 0; c < cols; c++) {
        const v = values[r][c];
        if (!(v > 0)) continue;
        const u = hi > lo ? (Math.log10(v) - lo) / (hi - lo) : 1;
        img.data.set([...ramp(u), 150], 4 * (r * cols + c));
      }
    }
    this.fieldImage = document.createElement("canvas");
    this.fieldImage.width = cols;
    this.fieldImage.height = rows;
    this.fieldImage.getContext("2d").putImageData(img, 0, 0);
    this.draw();
  }

  resize() {
    const dpr = window.devicePixelRatio || 1;
    const w = this.canvas.clientWidth, h = this.canvas.clientHeight;
    this.canvas.width = Math.max(1, Math.round(w * dpr));
    this.canvas.height = Math.max(1, Math.round(h * dpr));
    this.dpr = dpr;
    if (this.scene) {
      const pad = 14;
      const { width, height } = this.scene.size;
      this.scale = Math.min((w - 2 * pad) / width, (h - 2 * pad) / height);
      this.ox = (w - width * this.scale) / 2;
      this.oy = (h - height * this.scale) / 2;
    }
    this.draw();
  }

  // World metres (the frame's pose, path and trail) -> the drawing frame of the scene: the
  // map frame placed at its origin unturned (rendering.scene.drawing_xy), so the grid is
  // drawn axis-aligned and the page's up is the map's +y; angles lose the map's yaw.
  toDrawing(x, y) {
    const s = this.scene, yaw = s.yaw || 0;
    if (!yaw) return [x, y];
    const dx = x - s.origin[0], dy = y - s.origin[1], c = Math.cos(yaw), n = Math.sin(yaw);
    return [s.origin[0] + c * dx + n * dy, s.origin[1] + c * dy - n * dx];
  }

  worldToScreen(x, y) { return this.toScreen(...this.toDrawing(x, y)); }

  // drawing-frame metres (the scene's coordinates) -> CSS pixels of the canvas
  toScreen(x, y) {
    const s = this.scene;
    return [this.ox + (x - s.origin[0]) * this.scale,
      this.oy + (s.size.height - (y - s.origin[1])) * this.scale];
  }

  // A via point's position in page (client) coordinates, for tests and tooltips.
  screenOf(name) {
    const v = this.vias[name];
    const [x, y] = this.toScreen(v.x, v.y);
    const box = this.canvas.getBoundingClientRect();
    return { x: box.left + x, y: box.top + y };
  }

  viaAt(clientX, clientY) {
    if (!this.scene) return null;
    const box = this.canvas.getBoundingClientRect();
    const px = clientX - box.left, py = clientY - box.top;
    let best = null, bestD = 14;
    for (const v of this.scene.via_points) {
      const [x, y] = this.toScreen(v.x, v.y);
      const d = Math.hypot(x - px, y - py);
      if (d < bestD) { best = v.name; bestD = d; }
    }
    return best;
  }

  draw() {
    const ctx = this.ctx, s = this.scene;
    ctx.setTransform(this.dpr, 0, 0, this.dpr, 0, 0);
    ctx.clearRect(0, 0, this.canvas.width, this.canvas.height);
    if (!s) return;
    const W = s.size.width * this.scale, H = s.size.height * this.scale;
    ctx.imageSmoothingEnabled = false;
    ctx.drawImage(this.mapImage, this.ox, this.oy, W, H);
    if (this.fieldImage && this.field) {
      const st = this.field.stride * s.resolution * this.scale;
      ctx.drawImage(this.fieldImage, this.ox, this.oy,
        this.fieldImage.width * st, this.fieldImage.height * st);
    }
    this.drawZones();
    const f = this.frame;
    if (f && this.showPolicy) this.drawPolicy(f.policy);
    if (f) this.drawTrail();
    if (f && f.path.length) this.polyline(f.path, COLORS.path, 2.5, [7, 5], true);
    this.drawVias(f);
    if (f) this.drawRobot(f);
  }

  // A zone is its rectangles (one for a rectangle, a few per row run for a keepout mask),
  // filled as one path so they show no seams, and its outline, stroked; the label sits at
  // the top-left of its largest rectangle.
  drawZones() {
    const ctx = this.ctx;
    const active = Object.fromEntries((this.frame ? this.frame.zones : this.scene.zones)
      .map((z) => [z.name, z.active]));
    for (const z of this.scene.zones) {
      const rects = z.rects || [z.rect];
      const on = active[z.name];
      ctx.save();
      if (on) {
        ctx.fillStyle = COLORS.zoneOn;
        ctx.beginPath();
        for (const [x0, y0, x1, y1] of rects) {
          const [ax, ay] = this.toScreen(x0, y1), [bx, by] = this.toScreen(x1, y0);
          ctx.rect(ax, ay, bx - ax, by - ay);
        }
        ctx.fill();
      } else ctx.setLineDash([5, 4]);
      ctx.strokeStyle = COLORS.zoneLine;
      ctx.lineWidth = on ? 2 : 1.2;
      ctx.beginPath();
      for (const [xa, ya, xb, yb] of z.outline || outlineOf(z.rect)) {
        ctx.moveTo(...this.toScreen(xa, ya));
        ctx.lineTo(...this.toScreen(xb, yb));
      }
      ctx.stroke();
      const area = ([x0, y0, x1, y1]) => (x1 - x0) * (y1 - y0);
      const [lx0, , , ly1] = rects.reduce((a, b) => (area(b) > area(a) ? b : a));
      const [lx, ly] = this.toScreen(lx0, ly1);
      ctx.fillStyle = COLORS.zoneLine;
      ctx.font = "11px system-ui";
      ctx.fillText(`${z.name}${on ? " (forbidden)" : " (off)"}`, lx + 3, ly + 12);
      ctx.restore();
    }
  }

  drawPolicy(policy) {
    for (const { from, to } of policy) {
      const a = this.vias[from], b = this.vias[to];
      if (a && b) this.arrow(a, b, COLORS.policy);
    }
  }

  arrow(a, b, color) {
    const ctx = this.ctx;
    const [x0, y0] = this.toScreen(a.x, a.y), [x1, y1] = this.toScreen(b.x, b.y);
    const len = Math.hypot(x1 - x0, y1 - y0);
    if (len < 20) return;
    const ux = (x1 - x0) / len, uy = (y1 - y0) / len;
    const sx = x0 + ux * 10, sy = y0 + uy * 10, ex = x1 - ux * 11, ey = y1 - uy * 11;
    ctx.save();
    ctx.strokeStyle = ctx.fillStyle = color;
    ctx.lineWidth = 1.6;
    ctx.beginPath(); ctx.moveTo(sx, sy); ctx.lineTo(ex, ey); ctx.stroke();
    ctx.beginPath();
    ctx.moveTo(ex, ey);
    ctx.lineTo(ex - ux * 9 - uy * 4.5, ey - uy * 9 + ux * 4.5);
    ctx.lineTo(ex - ux * 9 + uy * 4.5, ey - uy * 9 - ux * 4.5);
    ctx.closePath(); ctx.fill();
    ctx.restore();
  }

  polyline(points, color, width, dash = [], world = false) {
    if (points.length < 2) return;
    const ctx = this.ctx;
    ctx.save();
    ctx.strokeStyle = color; ctx.lineWidth = width; ctx.setLineDash(dash);
    ctx.lineJoin = "round";
    ctx.beginPath();
    points.forEach(([x, y], i) => {
      const [px, py] = world ? this.worldToScreen(x, y) : this.toScreen(x, y);
      if (i) ctx.lineTo(px, py); else ctx.moveTo(px, py);
    });
    ctx.stroke();
    ctx.restore();
  }

  drawTrail() { this.polyline(this.trail, COLORS.trail, 2, [], true); }

  drawVias(f) {
    const ctx = this.ctx;
    const route = f ? [f.heading_to, ...f.route].filter(Boolean) : [];
    ctx.save();
    ctx.font = "11px system-ui";
    for (const v of this.scene.via_points) {
      const [x, y] = this.toScreen(v.x, v.y);
      const goal = f ? f.goal === v.name : v.goal;
      const start = f ? f.start === v.name : v.start;
      const r = this.hover === v.name ? 8 : 6;
      ctx.beginPath();
      ctx.arc(x, y, r, 0, 2 * Math.PI);
      ctx.fillStyle = goal ? COLORS.goal : start ? COLORS.start : COLORS.via;
      ctx.fill();
      ctx.lineWidth = 2;
      ctx.strokeStyle = "#fff";
      ctx.stroke();
      const k = route.indexOf(v.name);
      if (k >= 0) {
        ctx.beginPath(); ctx.arc(x, y, r + 4, 0, 2 * Math.PI);
        ctx.strokeStyle = COLORS.route; ctx.lineWidth = 2; ctx.stroke();
      }
      if (goal) { // the paper marks the goal with a cross
        ctx.strokeStyle = COLORS.goal; ctx.lineWidth = 2;
        ctx.beginPath(); ctx.moveTo(x - 11, y - 11); ctx.lineTo(x + 11, y + 11);
        ctx.moveTo(x + 11, y - 11); ctx.lineTo(x - 11, y + 11); ctx.stroke();
      }
    }
    this.drawLabels(route, f);
    ctx.restore();
  }

  // Each via point's name at the first of four places beside it where it covers no label
  // drawn before and no other via point; a name with no such place is left out (the one
  // under the pointer, start, goal and the route first, so they always keep theirs).
  drawLabels(route, f) {
    const ctx = this.ctx;
    const marks = this.scene.via_points.map((v) => this.toScreen(v.x, v.y));
    const rank = (v) => (this.hover === v.name ? 0 : (f ? f.start : v.start) === v.name
      || (f ? f.goal : v.goal) === v.name ? 1 : route.includes(v.name) ? 2 : 3);
    const order = this.scene.via_points.map((v, i) => i).sort((a, b) =>
      rank(this.scene.via_points[a]) - rank(this.scene.via_points[b]) || a - b);
    const taken = [];
    const free = (box, own) => !taken.some((t) => box.x0 < t.x1 && t.x0 < box.x1
      && box.y0 < t.y1 && t.y0 < box.y1) && !marks.some(([mx, my], j) => j !== own
      && mx > box.x0 - 6 && mx < box.x1 + 6 && my > box.y0 - 6 && my < box.y1 + 6);
    ctx.fillStyle = "#1d2630";
    for (const i of order) {
      const v = this.scene.via_points[i];
      const [x, y] = marks[i];
      const w = ctx.measureText(v.name).width;
      for (const [dx, dy] of [[9, -7], [9, 15], [-9 - w, -7], [-9 - w, 15]]) {
        const box = { x0: x + dx, x1: x + dx + w, y0: y + dy - 10, y1: y + dy + 2 };
        if (free(box, i)) { taken.push(box); ctx.fillText(v.name, x + dx, y + dy); break; }
      }
    }
  }

  drawRobot(f) {
    const ctx = this.ctx;
    const [x, y] = this.worldToScreen(f.pose.x, f.pose.y);
    const theta = f.pose.theta - (this.scene.yaw || 0); // the heading on the page
    const r = Math.max(5, this.scene.robot_radius * this.scale);
    ctx.save();
    ctx.beginPath(); ctx.arc(x, y, r, 0, 2 * Math.PI);
    ctx.fillStyle = f.steering ? COLORS.steering : COLORS.robot;
    ctx.globalAlpha = 0.9; ctx.fill();
    ctx.globalAlpha = 1; ctx.strokeStyle = "#fff"; ctx.lineWidth = 1.5; ctx.stroke();
    ctx.beginPath(); ctx.moveTo(x, y);
    ctx.lineTo(x + Math.cos(theta) * r * 1.4, y - Math.sin(theta) * r * 1.4);
    ctx.strokeStyle = "#1d2630"; ctx.lineWidth = 2.5; ctx.stroke();
    ctx.restore();
  }
}

// The four sides of a rectangle [x0, y0, x1, y1] as outline segments (a scene before version 2).
function outlineOf([x0, y0, x1, y1]) {
  return [[x0, y0, x1, y0], [x1, y0, x1, y1], [x1, y1, x0, y1], [x0, y1, x0, y0]];
}

// A perceptual ramp from dark blue (weak) to yellow (strong), like matplotlib's viridis.
function ramp(u) {
  const stops = [[68, 1, 84], [59, 82, 139], [33, 145, 140], [94, 201, 98], [253, 231, 37]];
  const t = Math.min(0.9999, Math.max(0, u)) * (stops.length - 1);
  const i = Math.floor(t), w = t - i, a = stops[i], b = stops[i + 1];
  return [0, 1, 2].map((k) => Math.round(a[k] + (b[k] - a[k]) * w));
}
