// The learning curve: episode durations (dots) and their moving average (line), on a canvas.
// The frame's `curve` spans every episode of the session: at most 200 dots, each the mean of
// `stride` consecutive episodes (varauto.commands.views.learning_curve).

export function drawCurve(canvas, curve, window = 10) {
  const dpr = globalThis.devicePixelRatio || 1;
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
  const values = curve.durations, n = values.length, k = curve.stride;
  if (!n) {
    ctx.fillText("no episode finished yet", L + 10, T + 20);
    return;
  }
  const ymax = niceMax(Math.max(...values));
  const episodes = curve.episodes;
  // x: the episode number at the middle of each dot's bin, 1 .. episodes
  const mid = (i) => i * k + (Math.min(k, episodes - i * k) + 1) / 2;
  const px = (e) => L + (episodes <= 1 ? 0.5 : (e - 1) / (episodes - 1)) * (w - L - R);
  const py = (v) => T + (1 - v / ymax) * (h - T - B);
  ctx.textAlign = "right";
  for (const v of [0, ymax / 2, ymax]) {
    ctx.fillText(v.toFixed(v < 10 ? 1 : 0), L - 4, py(v) + 4);
    ctx.beginPath(); ctx.moveTo(L, py(v)); ctx.lineTo(w - R, py(v)); ctx.stroke();
  }
  ctx.textAlign = "left";
  ctx.fillText("1", L, h - 5);
  ctx.textAlign = "right";
  ctx.fillText(String(episodes), w - R, h - 5);
  ctx.textAlign = "center";
  const what = k > 1 ? `all ${episodes} episodes, each dot the mean of ${k}`
    : `all ${episodes} episode${episodes === 1 ? "" : "s"}`;
  ctx.fillText(what, (L + w - R) / 2, h - 5);
  ctx.fillStyle = "rgba(23,105,170,0.45)";
  values.forEach((d, i) => ctx.fillRect(px(mid(i)) - 1.5, py(d) - 1.5, 3, 3));
  ctx.strokeStyle = "#1769aa";
  ctx.lineWidth = 2;
  ctx.beginPath();
  let sum = 0;
  values.forEach((d, i) => {
    sum += d;
    if (i >= window) sum -= values[i - window];
    const avg = sum / Math.min(i + 1, window);
    if (i) ctx.lineTo(px(mid(i)), py(avg)); else ctx.moveTo(px(mid(i)), py(avg));
  });
  ctx.stroke();
}

function niceMax(v) {
  if (!(v > 0)) return 1;
  const p = 10 ** Math.floor(Math.log10(v));
  for (const m of [1, 2, 2.5, 5, 10]) if (m * p >= v) return m * p;
  return 10 * p;
}
