// The panel's one mutable object. Every module that changes the panel gets it passed in; the
// browser tests read it as window.panel.state.

export function createState() {
  return {
    video: null, meta: null, doc: null,
    // save-queue.js
    baseVersion: 0, pending: [], inflight: null, retryTimer: null, lastError: null, idleWaiters: [],
    // history.js
    undo: [], redo: [],
    // what is being edited: joint is the one the next click places, selJoint the highlighted one
    frame: 0, step: 10, track: 1, joint: 0, selJoint: -1,
    view: { scale: 1, ox: 0, oy: 0 }, // cylinder.js
    img: null, imgFrame: -1,
    proposals: null, propIndex: 0,
    score: null, pointer: null, cursor: null,
    ghost: null, labelRects: [], // canvas-view.js: the current person's interpolated ghost, placed labels
    playing: false, // review.js
    renderQueued: false, hintTimer: null,
  };
}
