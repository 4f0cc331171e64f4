// Text labels on the canvas that must not cover each other (two proposals side by side, a
// person on the seam drawn at both edges). Pure: rectangles in, positions out.

/** Place each label {x, y, w, h} (y = its baseline, the preferred spot) at the first of its
 *  preferred spot, then ever higher steps of h + 2 px, that overlaps no label placed before it.
 *  Returns the placed rectangles {x, y, w, h} in the same order. */
export function placeLabels(labels, maxTries = 8) {
  const placed = [];
  const hits = (r) => placed.some((p) => r.x < p.x + p.w && p.x < r.x + r.w && r.y - r.h < p.y && p.y - p.h < r.y);
  for (const l of labels) {
    let r = { ...l };
    for (let k = 1; k <= maxTries && hits(r); k++) r = { ...l, y: l.y - k * (l.h + 2) };
    placed.push(r);
  }
  return placed;
}
