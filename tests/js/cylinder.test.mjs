// The panel's view transform on the 360° cylinder (web_static/js/annotate/cylinder.js).
import assert from "node:assert/strict";
import { test } from "node:test";

import { fitted, mod, panned, tileRange, toImage, toScreen, unwrapAround, zoomed } from "../../web_static/js/annotate/cylinder.js";

const W = 1000, H = 500;
const close = (a, b, eps = 1e-9) => assert.ok(Math.abs(a - b) <= eps, `${a} != ${b}`);

test("mod is the positive remainder, so negative columns wrap to the right edge", () => {
  assert.equal(mod(-1, W), W - 1);
  assert.equal(mod(W, W), 0);
  assert.equal(mod(2 * W + 3, W), 3);
});

test("a screen point maps to u = (ox + sx/scale) mod W, v = oy + sy/scale, and back", () => {
  const view = { scale: 0.5, ox: 900, oy: -20 };
  const p = toImage(view, W, 300, 100);
  close(p.raw, 1500);
  close(p.u, 500); // past the right edge: the left part of the image again
  close(p.v, 180);
  const s = toScreen(view, W, p.u, p.v, 1); // the copy of the tiling one width to the right
  close(s.x, 300);
  close(s.y, 100);
});

test("fitting centres the frame on the axis with room to spare", () => {
  const wide = fitted(W, H, 800, 800); // the width limits: bands above and below
  close(wide.scale, 0.8);
  close(wide.ox, 0);
  close(wide.oy, -(800 / 0.8 - H) / 2);
  const tall = fitted(W, H, 2000, 500); // the height limits: bands left and right
  close(tall.scale, 1);
  close(tall.ox, -(2000 - W) / 2);
  close(tall.oy, 0);
});

test("zoom keeps the image point under the cursor and is bounded", () => {
  const view = { scale: 1, ox: 950, oy: 0 };
  const before = toImage(view, W, 120, 80);
  const z = zoomed(view, W, H, 1000, 500, 120, 80, 2 ** (300 / 300));
  close(z.scale, 2);
  const after = toImage(z, W, 120, 80);
  close(after.u, before.u);
  close(after.v, before.v);
  assert.equal(zoomed(view, W, H, 1000, 500, 0, 0, 1e6).scale, 64);
  assert.equal(zoomed(view, W, H, 1000, 500, 0, 0, 1e-6).scale, 0.5); // half the fitted scale
});

test("panning moves the image with the pointer and keeps ox in [0, W)", () => {
  const view = { scale: 2, ox: 10, oy: 5 };
  const grabbed = toImage(view, W, 400, 300);
  const p = panned(view, W, 100, -40);
  assert.ok(p.ox >= 0 && p.ox < W);
  const under = toImage(p, W, 500, 260); // where the pointer is now
  close(under.u, grabbed.u);
  close(under.v, grabbed.v);
});

test("tileRange lists every copy of the image a canvas shows", () => {
  assert.deepEqual(tileRange({ scale: 1, ox: 0, oy: 0 }, W, 500), [0, 0]);
  assert.deepEqual(tileRange({ scale: 1, ox: 800, oy: 0 }, W, 500), [0, 1]); // the seam is on screen
  assert.deepEqual(tileRange({ scale: 0.25, ox: -100, oy: 0 }, W, 1000), [-1, 3]);
});

test("a person on the seam is unwrapped around their first joint", () => {
  const pts = [{ u: 990, v: 10 }, null, { u: 15, v: 40 }];
  const un = unwrapAround(pts, W);
  assert.equal(un[0].u, 990);
  assert.equal(un[1], null);
  assert.equal(un[2].u, 1015); // 25 px right of the neck, not 975 px left
  assert.equal(un[2].v, 40);
  assert.equal(unwrapAround([{ u: 10, v: 0 }, { u: 990, v: 0 }, null], W)[1].u, -10);
});
