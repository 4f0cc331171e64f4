// panotrack live view: 3D (viser, same origin through /viser/ws) beside the panorama with overlays.
// Plain script, no build step. Frame results arrive on /ws/tracks; the panorama image is pulled
// one at a time (the next request only after the previous image loaded), so a slow browser sees
// fewer images but never slows the tracker.
(function () {
  "use strict";
  const params = new URLSearchParams(location.search);
  const TOKEN = params.get("token");
  const $ = (id) => document.getElementById(id);
  const withToken = (url) => TOKEN ? url + (url.includes("?") ? "&" : "?") + "token=" + encodeURIComponent(TOKEN) : url;
  const wsBase = (location.protocol === "https:" ? "wss://" : "ws://") + location.host;

  const state = { session: null, info: null, ws: null, wsRetry: 500, lastFrame: null, imgBusy: false, imgWanted: null,
                  imgLast: -1e9, imgTimer: null, paused: true, framesSeen: 0, imagesShown: 0, seeking: false };
  window.__panotrack = state; // read by the browser test

  async function api(path, opts = {}) {
    const headers = Object.assign({ "Content-Type": "application/json" }, opts.headers || {});
    if (TOKEN) headers["X-Panotrack-Token"] = TOKEN;
    const r = await fetch(path, Object.assign({}, opts, { headers }));
    const text = await r.text();
    const body = text ? JSON.parse(text) : null;
    if (!r.ok) throw new Error((body && body.detail) ? (typeof body.detail === "string" ? body.detail : JSON.stringify(body.detail)) : r.statusText);
    return body;
  }

  function banner(msg) {
    const b = $("banner");
    b.hidden = !msg;
    b.textContent = msg || "";
  }

  // -- 3D view ---------------------------------------------------------------------------------
  $("viser").src = "/viser/?websocket=" + encodeURIComponent(withToken(wsBase + "/viser/ws"));

  // -- sessions --------------------------------------------------------------------------------
  async function refreshSessions(selectId) {
    const list = await api("/api/sessions");
    const sel = $("session");
    sel.innerHTML = "";
    for (const s of list) {
      const o = document.createElement("option");
      o.value = s.id;
      o.textContent = `${s.source} (${s.kind})`;
      sel.appendChild(o);
    }
    const pick = selectId || (list.find((s) => s.active) || list[0] || {}).id;
    if (pick) {
      sel.value = pick;
      selectSession(pick);
    }
    return list;
  }

  function selectSession(id) {
    if (state.session === id) return;
    state.session = id;
    state.lastFrame = null;
    for (const [el, ext] of [["export-jsonl", "tracks.jsonl"], ["export-viser", "recording.viser"], ["export-html", "recording.html"]]) {
      $(el).href = withToken(`/api/sessions/${id}/${ext}`);
    }
    $("play-recording").href = "/viser/?playbackPath=" + encodeURIComponent(withToken(`/api/sessions/${id}/recording.viser`));
    api(`/api/sessions/${id}/control`, { method: "POST", body: JSON.stringify({ action: "activate" }) }).catch(() => {});
    connectStream();
    pollInfo();
  }

  $("session").addEventListener("change", (e) => selectSession(e.target.value));

  $("open-form").addEventListener("submit", async (e) => {
    e.preventDefault();
    const source = $("source").value.trim();
    try {
      const s = await api("/api/sessions", { method: "POST", body: JSON.stringify({ source: source || null, strategy: $("strategy").value }) });
      banner("");
      await refreshSessions(s.id);
    } catch (err) {
      banner("cannot open " + (source || "the default scene") + ": " + err.message);
    }
  });

  // -- controls --------------------------------------------------------------------------------
  const control = (action, value) =>
    api(`/api/sessions/${state.session}/control`, { method: "POST", body: JSON.stringify({ action, value }) })
      .then(showInfo).catch((err) => banner(err.message));
  $("btn-play").addEventListener("click", () => control(state.info && state.info.playing ? "pause" : "play"));
  $("btn-step").addEventListener("click", () => control("step", 1));
  $("btn-back").addEventListener("click", () => control("step", -1));
  $("speed").addEventListener("change", (e) => control("speed", parseFloat(e.target.value)));
  $("seek").addEventListener("input", () => { state.seeking = true; $("frame-no").textContent = $("seek").value; });
  $("seek").addEventListener("change", (e) => { state.seeking = false; control("seek", parseInt(e.target.value, 10)); });
  $("strategy").addEventListener("change", (e) =>
    api(`/api/sessions/${state.session}/config`, { method: "PATCH", body: JSON.stringify({ strategy: e.target.value }) })
      .then(showInfo).catch((err) => banner(err.message)));
  $("param-form").addEventListener("submit", (e) => {
    e.preventDefault();
    const m = /^\s*([\w.]+)\s*=\s*(.+?)\s*$/.exec($("param").value);
    if (!m) { banner("parameter: write name=value, e.g. score_threshold=0.3"); return; }
    const value = isNaN(Number(m[2])) ? m[2] : Number(m[2]);
    api(`/api/sessions/${state.session}/config`, { method: "PATCH", body: JSON.stringify({ params: { [m[1]]: value } }) })
      .then((info) => { banner(""); showInfo(info); }).catch((err) => banner(err.message));
  });
  document.addEventListener("keydown", (e) => {
    if (e.target.tagName === "INPUT" || e.target.tagName === "SELECT") return;
    if (e.key === " ") { e.preventDefault(); $("btn-play").click(); }
    if (e.key === "ArrowRight") $("btn-step").click();
    if (e.key === "ArrowLeft") $("btn-back").click();
  });

  // -- status ----------------------------------------------------------------------------------
  function showInfo(info) {
    if (!info || info.id !== state.session) return;
    state.info = info;
    state.paused = !info.playing;
    const pill = $("state");
    pill.textContent = info.state;
    pill.className = "pill " + info.state;
    $("message").textContent = info.message || "";
    $("fps").textContent = `${info.fps.toFixed(1)} fps`;
    $("process-ms").textContent = `${info.process_ms.toFixed(1)} ms`;
    $("server-ms").textContent = `${info.server_ms.toFixed(2)} ms`;
    $("dropped").textContent = info.kind === "live" ? `${info.dropped} (reconnects ${info.reconnects})` : "–";
    $("btn-play").textContent = info.playing ? "❚❚" : "▶";
    $("scene").textContent = `${info.scene_updates} (${info.scene_skipped} skipped, ${info.scene_ms.toFixed(1)} ms each)`;
    $("params").textContent = Object.entries(info.params).map(([k, v]) => `${k}=${v}`).join(", ") || "defaults";
    const recorded = info.kind === "recorded";
    for (const id of ["btn-back", "btn-step", "seek", "speed"]) $(id).disabled = !recorded;
    if (recorded) {
      const max = info.frame_count ? info.frame_count - 1 : Math.max(info.cached - 1, 0);
      $("seek").max = String(max);
      if (!state.seeking && info.frame !== null) $("seek").value = String(info.frame);
    }
    if (document.activeElement !== $("strategy")) $("strategy").value = info.strategy;
  }

  async function pollInfo() {
    const id = state.session;
    try {
      if (id) showInfo(await api(`/api/sessions/${id}`));
    } catch (err) { /* the session may have been deleted; the list refresh tells */ }
    clearTimeout(pollInfo.timer);
    pollInfo.timer = setTimeout(pollInfo, 1000);
  }

  function showTimings(timing) {
    const body = $("timings").querySelector("tbody");
    body.innerHTML = "";
    for (const [k, v] of Object.entries(timing || {})) {
      const tr = document.createElement("tr");
      tr.innerHTML = `<td></td><td>${Number(v).toFixed(1)}</td>`;
      tr.firstChild.textContent = k;
      body.appendChild(tr);
    }
  }

  // -- frame stream ----------------------------------------------------------------------------
  function connectStream() {
    if (state.ws) { state.ws.onclose = null; state.ws.close(); }
    const id = state.session;
    const ws = new WebSocket(withToken(`${wsBase}/ws/tracks?session=${encodeURIComponent(id)}`));
    state.ws = ws;
    ws.onopen = () => { state.wsRetry = 500; };
    ws.onmessage = (ev) => {
      const m = JSON.parse(ev.data);
      if (m.type === "frame") onFrame(m);
      else if (m.type === "status") showInfo(m);
      else if (m.type === "error") banner(m.detail);
    };
    ws.onclose = () => {
      if (state.ws !== ws) return;
      // the server restarted or the network blinked: try again, backing off
      setTimeout(() => { if (state.ws === ws && state.session === id) connectStream(); }, state.wsRetry);
      state.wsRetry = Math.min(state.wsRetry * 2, 8000);
    };
  }

  function onFrame(m) {
    state.lastFrame = m;
    state.framesSeen += 1;
    $("frame-no").textContent = String(m.frame);
    if (!state.seeking) $("seek").value = String(m.frame);
    const target = m.tracks.find((t) => t.is_target);
    $("tracks").textContent = `${m.tracks.length} · ${target ? "#" + target.id : "none"}`;
    showTimings(m.timing_ms);
    requestImage(m.frame);
  }

  // The panorama is pulled, newest frame only, one image in flight and at most PANO_HZ a second:
  // each image is a resize + overlay + JPEG encode on the robot's CPU (~2-5 ms), while the 3D
  // view and /ws/tracks already carry every frame. Stepping or seeking while paused is not paced.
  const PANO_HZ = 4;
  function requestImage(frame) {
    state.imgWanted = frame;
    if (state.imgBusy) return;
    const wait = state.imgLast + 1000 / PANO_HZ - performance.now();
    if (wait > 0 && !state.paused) {
      if (!state.imgTimer) state.imgTimer = setTimeout(() => { state.imgTimer = null; if (state.imgWanted !== null) requestImage(state.imgWanted); }, wait);
      return;
    }
    state.imgBusy = true;
    state.imgLast = performance.now();
    const width = Math.min(1920, Math.max(320, Math.round($("pano-wrap").clientWidth * (window.devicePixelRatio || 1))));
    $("pano").src = withToken(`/api/sessions/${state.session}/frame.jpg?index=${frame}&width=${width}`);
    state.imgWanted = null;
  }
  const imgDone = () => {
    state.imgBusy = false;
    if (state.imgWanted !== null) requestImage(state.imgWanted);
  };
  $("pano").addEventListener("load", () => { state.imagesShown += 1; imgDone(); });
  $("pano").addEventListener("error", imgDone);

  // -- start -----------------------------------------------------------------------------------
  (async function start() {
    try {
      const info = await api("/api/info");
      if (info.startup_error) banner("the start-up source failed: " + info.startup_error);
      $("param-names").innerHTML = info.params.map((p) => `<option value="${p}=">`).join("");
      const files = await api("/api/files");
      $("files").innerHTML = files.files.map((f) => `<option value="${f.name.replace(/"/g, "&quot;")}">`).join("");
      const list = await refreshSessions();
      if (!list.length && !info.startup_error) banner("no session: open a source above");
    } catch (err) {
      banner("cannot reach the server: " + err.message);
    }
  })();
})();
