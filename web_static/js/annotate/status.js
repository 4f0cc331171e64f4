// The status bar's save state and the short-lived hint over the canvas.

export const $ = (id) => document.getElementById(id);

const HINT_MS = 2500;

export function setStatus(text, cls) {
  const el = $("save-status");
  el.textContent = text;
  el.className = cls || "";
}

export function hint(S, text) {
  const el = $("hint");
  el.textContent = text;
  el.style.display = text ? "block" : "none";
  clearTimeout(S.hintTimer);
  S.hintTimer = setTimeout(() => { el.style.display = "none"; }, HINT_MS);
}
