// The Score panel: M1, M2, M3 of the paper (eqs. 7-9), the detection range, and the error and
// tracked fraction by distance, from the server's score answer.

import { $ } from "./status.js";

export function fmt(x, nd = 3) { return x == null ? "–" : Number(x).toFixed(nd); }

export function showScore(s) {
  $("score-panel").hidden = false;
  $("m1").textContent = fmt(s.M1);
  $("m2").textContent = fmt(s.M2);
  $("m3").textContent = s.M3 == null ? "–" : `${fmt(s.M3)} m`;
  $("range").textContent = s.detection_range_m == null ? "–" : `${fmt(s.detection_range_m, 2)} m`;
  $("score-meta").textContent = `${s.tracked_frames}/${s.annotated_frames} frames · ${s.frag} id(s)`;
  const bins = s.error_by_distance || [];
  $("dist-table").innerHTML = "<tr><th>distance</th><th>frames</th><th>tracked</th><th>error (m)</th></tr>" +
    bins.map((b) => `<tr><td>${b.lo_m}-${b.hi_m} m</td><td>${b.annotated}</td><td>${b.tracked}</td><td>${fmt(b.mean_error_m)}</td></tr>`).join("");
  drawDistChart(bins);
}

// mean error as bars (scaled to the largest, at least 5 cm) and tracked fraction as dots, per bin
function drawDistChart(bins) {
  const c = $("dist-chart");
  const dpr = window.devicePixelRatio || 1;
  const w = c.clientWidth || 280, h = c.clientHeight || 110;
  c.width = w * dpr; c.height = h * dpr;
  const g = c.getContext("2d");
  g.setTransform(dpr, 0, 0, dpr, 0, 0);
  g.clearRect(0, 0, w, h);
  if (!bins.length) return;
  const maxErr = Math.max(0.05, ...bins.map((b) => b.mean_error_m || 0));
  const bw = (w - 30) / bins.length;
  g.font = "10px system-ui";
  g.fillStyle = "#8d96a3";
  g.fillText(`${maxErr.toFixed(2)} m`, 2, 10);
  bins.forEach((b, i) => {
    const x = 26 + i * bw;
    if (b.mean_error_m != null) {
      const bh = (b.mean_error_m / maxErr) * (h - 28);
      g.fillStyle = "#3d8bfd";
      g.fillRect(x + 2, h - 14 - bh, bw - 4, bh);
    }
    if (b.tracked_fraction != null) {
      g.fillStyle = "#3ccf7a";
      g.beginPath();
      g.arc(x + bw / 2, h - 14 - b.tracked_fraction * (h - 28), 3, 0, 2 * Math.PI);
      g.fill();
    }
    g.fillStyle = "#8d96a3";
    g.fillText(`${b.lo_m}`, x + 2, h - 3);
  });
}
