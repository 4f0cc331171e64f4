// A canvas drawn at the screen's pixel density.

/** Size canvas `c` to its CSS box (or w × h when it has none) at devicePixelRatio and clear it:
 *  {g, w, h} with g drawing in CSS pixels. */
export function fitCanvas(c, w = 0, h = 0) {
  const dpr = window.devicePixelRatio || 1;
  w = c.clientWidth || w;
  h = c.clientHeight || h;
  c.width = w * dpr;
  c.height = h * dpr;
  const g = c.getContext("2d");
  g.setTransform(dpr, 0, 0, dpr, 0, 0);
  g.clearRect(0, 0, w, h);
  return { g, w, h };
}
