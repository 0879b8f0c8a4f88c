// The learning curve: episode durations (dots) and their moving average (line), on a canvas.
// Small on purpose: one series, a few hundred points, redrawn when an episode ends.

export function drawCurve(canvas, durations, window = 10) {
  const dpr = window_dpr();
  const w = canvas.clientWidth, h = canvas.clientHeight;
  canvas.width = Math.round(w * dpr);
  canvas.height = Math.round(h * dpr);
  const ctx = canvas.getContext("2d");
  ctx.setTransform(dpr, 0, 0, dpr, 0, 0);
  ctx.clearRect(0, 0, w, h);
  const L = 38, R = 8, T = 8, B = 20;
  ctx.font = "11px system-ui";
  ctx.fillStyle = "#66737f";
  ctx.strokeStyle = "#d9dee3";
  ctx.strokeRect(L, T, w - L - R, h - T - B);
  if (!durations.length) {
    ctx.fillText("no episode finished yet", L + 10, T + 20);
    return;
  }
  const n = durations.length;
  const ymax = niceMax(Math.max(...durations));
  const px = (i) => L + (n === 1 ? 0.5 : i / (n - 1)) * (w - L - R);
  const py = (v) => T + (1 - v / ymax) * (h - T - B);
  ctx.textAlign = "right";
  for (const v of [0, ymax / 2, ymax]) {
    ctx.fillText(v.toFixed(v < 10 ? 1 : 0), L - 4, py(v) + 4);
    ctx.beginPath(); ctx.moveTo(L, py(v)); ctx.lineTo(w - R, py(v)); ctx.stroke();
  }
  ctx.textAlign = "center";
  ctx.fillText(`last ${n} episodes`, (L + w - R) / 2, h - 5);
  ctx.fillStyle = "rgba(23,105,170,0.45)";
  durations.forEach((d, i) => ctx.fillRect(px(i) - 1.5, py(d) - 1.5, 3, 3));
  ctx.strokeStyle = "#1769aa";
  ctx.lineWidth = 2;
  ctx.beginPath();
  let sum = 0;
  durations.forEach((d, i) => {
    sum += d;
    if (i >= window) sum -= durations[i - window];
    const avg = sum / Math.min(i + 1, window);
    if (i) ctx.lineTo(px(i), py(avg)); else ctx.moveTo(px(i), py(avg));
  });
  ctx.stroke();
}

function window_dpr() { return globalThis.devicePixelRatio || 1; }

function niceMax(v) {
  if (!(v > 0)) return 1;
  const p = 10 ** Math.floor(Math.log10(v));
  for (const m of [1, 2, 2.5, 5, 10]) if (m * p >= v) return m * p;
  return 10 * p;
}
