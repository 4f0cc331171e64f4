// The panel's view of the panorama as a cylinder. Pure: no DOM, so tests run it in Node.
//
// A view is {scale, ox, oy} in CSS pixels of the canvas; the screen point (sx, sy) shows
//   u = (ox + sx / scale) mod W,   v = oy + sy / scale
// so the frame is drawn tiled horizontally (copy k shifted by k·W) and panning never ends.

export const mod = (a, n) => ((a % n) + n) % n;

/** The image point under screen point (sx, sy); `raw` is u before the modulo (zoom keeps it). */
export function toImage(view, W, sx, sy) {
  const raw = view.ox + sx / view.scale;
  return { u: mod(raw, W), v: view.oy + sy / view.scale, raw };
}

/** Where image point (u, v) of tile copy k lands on screen. */
export function toScreen(view, W, u, v, k = 0) {
  return { x: (u + k * W - view.ox) * view.scale, y: (v - view.oy) * view.scale };
}

/** The whole W×H frame in a w×h canvas, centred on the axis that has room to spare. */
export function fitted(W, H, w, h) {
  const scale = Math.min(w / W, h / H);
  const view = { scale, ox: 0, oy: -(h / scale - H) / 2 };
  if (w / scale > W) view.ox = -(w / scale - W) / 2;
  return view;
}

/** Zoom by `factor` about screen point (sx, sy): that image point stays under it. The scale
 *  is kept between half the fitted scale and 64×. */
export function zoomed(view, W, H, w, h, sx, sy, factor) {
  const p = toImage(view, W, sx, sy);
  const fit = Math.min(w / W, h / H);
  const scale = Math.max(fit * 0.5, Math.min(64, view.scale * factor));
  return { scale, ox: p.raw - sx / scale, oy: p.v - sy / scale };
}

/** The view after the pointer moved by (dx, dy): the image follows it. ox is kept in [0, W),
 *  the same view on the cylinder with small numbers. */
export function panned(view, W, dx, dy) {
  return { scale: view.scale, ox: mod(view.ox - dx / view.scale, W), oy: view.oy - dy / view.scale };
}

/** The tile copies k (image shifted by k·W) that a canvas w CSS pixels wide shows. */
export function tileRange(view, W, w) {
  return [Math.floor(view.ox / W), Math.floor((view.ox + w / view.scale) / W)];
}

/** The joints of one person unwrapped around the first labelled one (u may leave [0, W)), so a
 *  person on the seam is drawn in one piece. `pts` holds {u, v, ...} or null per joint. */
export function unwrapAround(pts, W) {
  const anchor = pts.find((p) => p);
  if (!anchor) return pts;
  return pts.map((p) => (p ? { ...p, u: anchor.u + (mod(p.u - anchor.u + W / 2, W) - W / 2) } : null));
}
