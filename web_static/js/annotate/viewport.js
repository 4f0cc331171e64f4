// The canvas's view of the frame: fit, zoom and the view transform bound to the panel's state
// (the pure transform is cylinder.js).

import { fitted, toImage, toScreen, zoomed } from "./cylinder.js";

export const canvasSize = (canvas) => ({ w: canvas.clientWidth, h: canvas.clientHeight });

export function fitView(app) {
  const { S } = app;
  if (!S.meta) return;
  const { w, h } = canvasSize(app.canvas);
  S.view = fitted(S.meta.width, S.meta.height, w, h);
  app.render();
}

export function zoomAt(app, sx, sy, factor) {
  const { S } = app;
  if (!S.meta) return;
  const { w, h } = canvasSize(app.canvas);
  S.view = zoomed(S.view, S.meta.width, S.meta.height, w, h, sx, sy, factor);
  app.render();
}

export const imageAt = (S, sx, sy) => toImage(S.view, S.meta.width, sx, sy);
export const screenAt = (S, u, v, k = 0) => toScreen(S.view, S.meta.width, u, v, k);
