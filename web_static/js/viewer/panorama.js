// The panorama beside the 3D view, pulled from the server at the pace pacing.js sets, and the
// canvas over it that rings the selected person.

import { fitCanvas } from "./canvas.js";
import { panoramaWait } from "./pacing.js";
import { $ } from "./status.js";

const KEEP_RESULTS = 32; // frame results kept for the images in flight (the image lags the stream)

/** Ask for frame's panorama: now, when the pace allows, or after the image in flight. */
export function requestImage(app, frame) {
  const { state } = app;
  state.imgWanted = frame;
  if (state.imgBusy) return;
  const wait = panoramaWait(state.imgLast, performance.now(), state.paused);
  if (wait > 0) {
    if (!state.imgTimer) state.imgTimer = setTimeout(() => { state.imgTimer = null; if (state.imgWanted !== null) requestImage(app, state.imgWanted); }, wait);
    return;
  }
  state.imgBusy = true;
  state.imgLast = performance.now();
  state.imgRequested = frame;
  // the width the element shows on this screen: the server resizes, so the browser does not
  const width = Math.min(1920, Math.max(320, Math.round($("pano-wrap").clientWidth * (window.devicePixelRatio || 1))));
  $("pano").src = app.withToken(`/api/sessions/${state.session}/frame.jpg?index=${frame}&width=${width}`);
  state.imgWanted = null;
}

/** Remember a frame result for the panorama that will show it. */
export function keepResult(state, m) {
  state.results.set(m.frame, m);
  while (state.results.size > KEEP_RESULTS) state.results.delete(state.results.keys().next().value);
}

/** The frame result of the image on screen (else the newest one). */
export const shownResult = (state) => state.results.get(state.imgFrame) || state.lastFrame;

/** Where the image is drawn inside the element (object-fit: contain), in CSS pixels. */
export function imageRect(img) {
  const ew = img.clientWidth, eh = img.clientHeight;
  const iw = img.naturalWidth || 2, ih = img.naturalHeight || 1;
  const s = Math.min(ew / iw, eh / ih);
  return { x: (ew - iw * s) / 2, y: (eh - ih * s) / 2, w: iw * s, h: ih * s };
}

/** Ring the selected person on the canvas over the image. */
export function drawPanoramaMarks(app) {
  const { state } = app;
  const img = $("pano");
  const { g } = fitCanvas($("pano-marks"));
  const r = shownResult(state);
  if (state.selected == null || !r || !img.naturalWidth) return;
  const t = r.tracks.find((x) => x.id === state.selected);
  if (!t) return;
  const rect = imageRect(img);
  const [W, H] = r.image_size;
  const sx = rect.w / W, sy = rect.h / H;
  const [u0, v0, u1, v1] = t.box || [t.neck[0] - W / 80, t.neck[1], t.neck[0] + W / 80, t.ankle[1]];
  g.strokeStyle = "#fff";
  g.lineWidth = 2;
  const cy = rect.y + ((v0 + v1) / 2) * sy, ry = ((v1 - v0) / 2) * sy + 6, rx = Math.max(((u1 - u0) / 2) * sx + 6, 10);
  for (const shift of [0, -W, W]) { // a person on the seam is ringed at both edges
    const cx = rect.x + (((u0 + u1) / 2) + shift) * sx;
    if (cx + rx < rect.x || cx - rx > rect.x + rect.w) continue;
    g.beginPath();
    g.ellipse(cx, cy, rx, ry, 0, 0, 2 * Math.PI);
    g.stroke();
  }
}

export function bindPanorama(app) {
  const { state } = app;
  const done = () => {
    state.imgBusy = false;
    if (state.imgWanted !== null) requestImage(app, state.imgWanted);
  };
  $("pano").addEventListener("load", () => { state.imagesShown += 1; state.imgFrame = state.imgRequested; drawPanoramaMarks(app); done(); });
  $("pano").addEventListener("error", done);
  window.addEventListener("resize", () => drawPanoramaMarks(app));
}
