// Drawing the frame canvas: the image tiled around the cylinder with its seam, the people of this
// frame, the current person's ghost between keyframes, the tracker's proposals and, after Score,
// where the scorer put the target. Names are placed last, so that none covers another.

import { tileRange, unwrapAround } from "./cylinder.js";
import { JOINT_LABEL, visibility } from "./document.js";
import { ghostAt } from "./interp.js";
import { placeLabels } from "./labels.js";
import { PROPOSAL_COLOR, colorOf } from "./palette.js";
import { fmt } from "./score-panel.js";
import { canvasSize, screenAt } from "./viewport.js";

export function drawFrame(S, canvas) {
  const ctx = canvas.getContext("2d");
  const dpr = window.devicePixelRatio || 1;
  const { w, h } = canvasSize(canvas);
  if (canvas.width !== Math.round(w * dpr) || canvas.height !== Math.round(h * dpr)) {
    canvas.width = Math.round(w * dpr);
    canvas.height = Math.round(h * dpr);
  }
  ctx.setTransform(dpr, 0, 0, dpr, 0, 0);
  ctx.fillStyle = "#0c0e11";
  ctx.fillRect(0, 0, w, h);
  if (!S.meta) return;
  const W = S.meta.width, H = S.meta.height, sc = S.view.scale;
  const [k0, k1] = tileRange(S.view, W, w);
  ctx.imageSmoothingEnabled = sc < 2; // zoomed in, the annotator wants to see pixels
  for (let k = k0; k <= k1; k++) {
    const p = screenAt(S, 0, 0, k);
    if (S.img && S.imgFrame === S.frame) ctx.drawImage(S.img, p.x, p.y, W * sc, H * sc);
    else { ctx.fillStyle = "#1a1e24"; ctx.fillRect(p.x, p.y, W * sc, H * sc); }
    // the seam: column W is column 0
    ctx.save();
    ctx.strokeStyle = "rgba(255,255,255,.35)";
    ctx.setLineDash([4, 6]);
    ctx.beginPath();
    ctx.moveTo(p.x, p.y); ctx.lineTo(p.x, p.y + H * sc);
    ctx.stroke();
    ctx.restore();
  }
  if (!S.doc) return;
  const labels = [];
  S.ghost = ghostAt(S.doc, S.track, S.frame, W);
  if (S.ghost) drawPerson(S, ctx, S.ghost, { ghost: true }, k0, k1, labels);
  if (S.proposals) S.proposals.forEach((p, i) => drawPerson(S, ctx, p, { proposal: true, highlighted: i === S.propIndex }, k0, k1, labels));
  for (const a of S.doc.annotations) if (a.image_id === S.frame) drawPerson(S, ctx, a, { current: a.track_id === S.track }, k0, k1, labels);
  drawLabels(S, ctx, labels, w);
  if (S.score && S.score.sequence) {
    const m = S.score.sequence.find((x) => x.frame === S.frame);
    if (m) drawScoreBadge(ctx, m, w);
  }
}

const GHOST_COLOR = "#cfd6ff";

function drawPerson(S, ctx, a, opt, k0, k1, labels) {
  const pts = [0, 1, 2].map((j) => (visibility(a, j) > 0 ? { u: a.keypoints[j * 3], v: a.keypoints[j * 3 + 1], vis: visibility(a, j) } : null));
  if (!pts.some((p) => p)) return;
  const un = unwrapAround(pts, S.meta.width);
  const color = opt.proposal ? PROPOSAL_COLOR : opt.ghost ? GHOST_COLOR : colorOf(S.doc, a.track_id);
  const interp = !opt.proposal && a.keyframe === false;
  // one tile beyond each side: a person unwrapped past the seam shows from the neighbouring copy
  for (let k = k0 - 1; k <= k1 + 1; k++) {
    const s = un.map((p) => (p ? screenAt(S, p.u, p.v, k) : null));
    ctx.save();
    ctx.lineWidth = opt.current ? 2.5 : 1.5;
    ctx.strokeStyle = color;
    ctx.globalAlpha = (opt.proposal && !opt.highlighted) || opt.ghost ? 0.6 : 1;
    if (opt.ghost) ctx.setLineDash([2, 4]);
    else if (interp || opt.proposal) ctx.setLineDash([6, 4]);
    if (s[0]) for (const j of [1, 2]) if (s[j]) { ctx.beginPath(); ctx.moveTo(s[0].x, s[0].y); ctx.lineTo(s[j].x, s[j].y); ctx.stroke(); }
    ctx.setLineDash([]);
    s.forEach((p, j) => {
      if (!p) return;
      const sel = opt.current && j === S.selJoint;
      const r = sel ? 7 : 5.5;
      ctx.beginPath();
      if (j === 0) ctx.arc(p.x, p.y, r, 0, 2 * Math.PI);
      else ctx.rect(p.x - r, p.y - r, 2 * r, 2 * r);
      ctx.fillStyle = interp ? "rgba(154,167,255,.25)" : pts[j].vis === 1 ? "rgba(0,0,0,.4)" : color;
      if (!opt.proposal && !opt.ghost) ctx.fill();
      ctx.strokeStyle = sel ? "#fff" : interp ? "#9aa7ff" : color;
      ctx.stroke();
      if (pts[j].vis === 1) { // occluded: a cross
        ctx.beginPath();
        ctx.moveTo(p.x - r, p.y - r); ctx.lineTo(p.x + r, p.y + r);
        ctx.moveTo(p.x + r, p.y - r); ctx.lineTo(p.x - r, p.y + r);
        ctx.stroke();
      }
      ctx.fillStyle = "#fff";
      ctx.font = "11px system-ui";
      ctx.fillText(JOINT_LABEL[j], p.x + r + 2, p.y - r);
    });
    const top = s[0] || s.find((p) => p);
    const text = opt.proposal ? `tracker #${a.track_id}${a.is_target ? " (target)" : ""}`
      : opt.ghost ? `#${a.track_id} ghost: Enter keeps it` : `#${a.track_id}${interp ? " interp." : ""}`;
    labels.push({ text, color, x: top.x - 12, y: top.y - 12, rank: opt.proposal ? 1 : opt.ghost ? 2 : 0 });
    ctx.restore();
  }
}

// every label at its spot, moved up where it would cover one placed before it (people's names
// first, then proposals, then the ghost); the placed rectangles stay in S.labelRects (the
// browser test reads them)
function drawLabels(S, ctx, labels, w) {
  ctx.save();
  ctx.font = "bold 12px system-ui";
  const visible = labels.map((l) => ({ ...l, w: ctx.measureText(l.text).width, h: 12 }))
    .filter((l) => l.x < w && l.x + l.w > 0).sort((a, b) => a.rank - b.rank);
  const placed = placeLabels(visible);
  placed.forEach((r) => { ctx.fillStyle = r.color; ctx.fillText(r.text, r.x, r.y); });
  ctx.restore();
  S.labelRects = placed.map(({ text, x, y, w: lw, h }) => ({ text, x, y, w: lw, h }));
}

function drawScoreBadge(ctx, m, w) {
  const txt = m.status === "tracked" ? `tracked by #${m.track_id}, error ${fmt(m.error_m)} m` : `target ${m.status.replace(/_/g, " ")}`;
  ctx.save();
  ctx.font = "12px system-ui";
  ctx.fillStyle = m.status === "tracked" ? "rgba(60,207,122,.85)" : "rgba(239,91,91,.85)";
  const tw = ctx.measureText(txt).width + 12;
  ctx.fillRect(w - tw - 8, 8, tw, 20);
  ctx.fillStyle = "#111";
  ctx.fillText(txt, w - tw - 2, 22);
  ctx.restore();
}
