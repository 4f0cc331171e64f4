// The panorama beside the 3D view, pulled from the server at the pace pacing.js sets.

import { panoramaWait } from "./pacing.js";
import { $ } from "./status.js";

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
  // the width the element shows on this screen: the server resizes, so the browser does not
  const width = Math.min(1920, Math.max(320, Math.round($("pano-wrap").clientWidth * (window.devicePixelRatio || 1))));
  $("pano").src = app.withToken(`/api/sessions/${state.session}/frame.jpg?index=${frame}&width=${width}`);
  state.imgWanted = null;
}

export function bindPanorama(app) {
  const { state } = app;
  const done = () => {
    state.imgBusy = false;
    if (state.imgWanted !== null) requestImage(app, state.imgWanted);
  };
  $("pano").addEventListener("load", () => { state.imagesShown += 1; done(); });
  $("pano").addEventListener("error", done);
}
