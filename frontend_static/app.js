// The dashboard: session status, source and frame, the config form, selection and timings, robot files, and
// the viser scene (same origin, /scene/). It polls /api/health and refetches what a new generation changed,
// so edits made in the 3D scene's panels show here too.

import { ApiError, getJSON, sendBody, sendJSON } from "./api.js";
import { ConfigForm } from "./form.js";

const $ = (id) => document.getElementById(id);
const state = { generation: -1, done: -1, frames: 0, form: null, frameList: [] };

function fmt(value, digits = 3) {
  return value === null || value === undefined ? "–" : Number(value).toFixed(digits);
}

function showError(text) {
  $("error").textContent = text || "";
  $("error").hidden = !text;
}

function report(err, where) {
  if (err instanceof ApiError) {
    const rest = state.form ? state.form.showErrors(err.errors) : err.errors;
    if (rest.length || !err.errors.length) showError(`${where}: ${err.message}`);
    return;
  }
  showError(`${where}: ${err.message || err}`);
}

// ------------------------------------------------------------------ status and frames
function renderHealth(h) {
  const status = $("status");
  status.textContent = h.error ? "error" : h.busy || h.done_generation < h.generation ? "computing…" : "up to date";
  status.className = `badge ${h.error ? "bad" : h.busy ? "busy" : "ok"}`;
  status.title = `generation ${h.generation}, finished ${h.done_generation}`;
  $("source-name").textContent = h.source || "(unnamed source)";
  $("frame-count").textContent = h.frames;
  const index = $("frame-index");
  index.max = Math.max(0, h.frames - 1);
  if (document.activeElement !== index) index.value = h.frame_index;
  $("undo").disabled = !h.can_undo;
  $("redo").disabled = !h.can_redo;
  const stamp = state.frameList[h.frame_index];
  $("frame-stamp").textContent = stamp && stamp.stamp !== null ? `t = ${stamp.stamp.toFixed(3)} s` : "";
  if (h.error) showError(`engine: ${h.error}`);
}

async function selectFrame(index) {
  try {
    await sendJSON("PUT", "/api/frames/current", { index });
    showError("");
  } catch (err) { report(err, "frame"); }
  poll();
}

async function loadFrames() {
  const frames = await getJSON("/api/frames");
  state.frameList = frames.frames;
  state.frames = frames.count;
}

async function loadDataList() {
  const list = $("data-list");
  list.replaceChildren();
  const entries = [{ name: "sample", folder: true, bytes: 0 }, ...await getJSON("/api/data")];
  for (const entry of entries) {
    const item = document.createElement("li");
    const button = document.createElement("button");
    button.type = "button";
    button.textContent = "open";
    button.addEventListener("click", () => openSource(entry.name));
    item.append(button, ` ${entry.name}${entry.folder ? "/" : ""}`);
    list.append(item);
  }
}

async function openSource(path) {
  try {
    const out = await sendJSON("POST", "/api/source", { path });
    $("upload-msg").textContent = `opened ${out.path}: ${out.frames} frames`;
    await loadFrames();
  } catch (err) { report(err, "open"); }
  poll();
}

async function upload(files) {
  if (!files.length) return;
  const body = new FormData();
  for (const file of files) body.append("file", file, file.webkitRelativePath || file.name);
  $("upload-msg").textContent = `uploading ${files.length} file(s)…`;
  try {
    const out = await sendBody("/api/upload", body);
    $("upload-msg").textContent = `uploaded ${out.path} (${out.bytes} bytes): ${out.frames} frames`;
    await Promise.all([loadFrames(), loadDataList()]);
  } catch (err) {
    $("upload-msg").textContent = "";
    report(err, "upload");
  }
  poll();
}

// ------------------------------------------------------------------ result
function renderSelection(result) {
  const dl = $("selection");
  dl.replaceChildren();
  const sel = result.selected;
  const rows = [["mode", `${result.mode}${result.mode_used !== result.mode ? ` (ran ${result.mode_used})` : ""}`]];
  if (sel) {
    rows.push(["selected", sel.kind === "lnp" ? `LNP #${sel.index}` : sel.kind]);
    rows.push(["azimuth a", `${fmt(sel.azimuth)} rad`], ["elevation b", `${fmt(sel.elevation)} rad`]);
    rows.push(["rho", `${fmt(sel.rho, 2)} m`], ["cost", fmt(sel.cost)], ["why", sel.reason]);
  }
  rows.push(["command v", `${fmt(result.command.v, 2)} m/s`], ["command w", `${fmt(result.command.w, 2)} rad/s`]);
  const set = result.lnps ? result[result.lnps] : null;
  rows.push(["LNPs", set ? `${set.count} ${set.kind}` : "0"], ["V_th", fmt(result.v_th, 4)]);
  for (const [key, value] of rows) {
    const dt = document.createElement("dt");
    const dd = document.createElement("dd");
    dt.textContent = key;
    dd.textContent = value;
    dd.dataset.key = key;
    dl.append(dt, dd);
  }
  const warnings = $("warnings");
  warnings.replaceChildren(...result.warnings.map((w) => Object.assign(document.createElement("li"),
    { textContent: w })));
  drawChart(set, sel);
}

function drawChart(set, sel) {
  const canvas = $("lnp-chart");
  const ctx = canvas.getContext("2d");
  const { width, height } = canvas;
  ctx.clearRect(0, 0, width, height);
  ctx.strokeStyle = "#889";
  ctx.beginPath();
  ctx.moveTo(0, height - 12);
  ctx.lineTo(width, height - 12);
  ctx.moveTo(width / 2, 0);
  ctx.lineTo(width / 2, height - 12);
  ctx.stroke();
  ctx.fillStyle = "#667";
  ctx.font = "10px sans-serif";
  ctx.fillText("-π", 2, height - 1);
  ctx.fillText("a = 0", width / 2 - 12, height - 1);
  ctx.fillText("π", width - 10, height - 1);
  if (!set) return;
  const colors = { navigable: "#2a9d4b", "non-navigable": "#d1495b", "outside-fov": "#6c8ebf" };
  for (const lnp of set.lnps) {
    const x = ((lnp.azimuth + Math.PI) / (2 * Math.PI)) * width;
    const cost = lnp.cost ?? 1;
    const h = Math.max(1, cost * (height - 16));
    const selected = sel && sel.kind === "lnp" && sel.index === lnp.index;
    ctx.fillStyle = selected ? "#f2a900" : colors[lnp.status] || "#999";
    ctx.fillRect(x - 2, height - 12 - h, selected ? 5 : 4, h);
  }
}

function renderTimings(result) {
  const body = $("timings").querySelector("tbody");
  body.replaceChildren();
  for (const [stage, ms] of Object.entries(result.timings)) {
    const tr = document.createElement("tr");
    for (const text of [stage, ms.toFixed(1), result.recomputed[stage] ? "✓" : "cached"]) {
      tr.append(Object.assign(document.createElement("td"), { textContent: text }));
    }
    body.append(tr);
  }
  const tr = document.createElement("tr");
  tr.className = "total";
  for (const text of ["total", result.total_ms.toFixed(1), ""]) {
    tr.append(Object.assign(document.createElement("td"), { textContent: text }));
  }
  body.append(tr);
}

// ------------------------------------------------------------------ config
async function changeConfig(path, patch) {
  try {
    const out = await sendJSON("PATCH", "/api/config", patch);
    state.form.setMessage(path, "");
    state.form.update(out.config);
    showError("");
  } catch (err) { report(err, path); }
  poll();
}

async function importFile(file) {
  if (!file) return;
  const text = await file.text();
  try {
    const out = await sendBody(`/api/import?filename=${encodeURIComponent(file.name)}`, text, "text/plain");
    $("import-msg").textContent = `${file.name} (${out.format}): set ${out.set.length} parameters`;
    showError("");
  } catch (err) {
    $("import-msg").textContent = "nothing was applied";
    report(err, "import");
  }
  $("import-file").value = "";
  poll();
}

function exportLinks() {
  const node = encodeURIComponent($("export-node").value.trim() || "vg_nav");
  for (const link of $("export-buttons").querySelectorAll("a[data-format]")) {
    link.href = `/api/export?format=${link.dataset.format}&node=${node}`;
  }
}

async function fit() {
  $("fit").disabled = true;
  $("fit-msg").textContent = "fitting… (seconds to a minute)";
  try {
    const out = await sendJSON("POST", "/api/fit");
    $("fit-msg").textContent = `ELBO ${out.elbo_before.toFixed(1)} → ${out.elbo_after.toFixed(1)} nats` +
      (out.notes.length ? `; ${out.notes.join("; ")}` : "");
  } catch (err) {
    $("fit-msg").textContent = "";
    report(err, "fit");
  }
  $("fit").disabled = false;
  poll();
}

// ------------------------------------------------------------------ polling
let polling = false;
async function poll() {
  if (polling) return;
  polling = true;
  try {
    const h = await getJSON("/api/health");
    if (h.generation !== state.generation) {
      state.generation = h.generation;
      if (h.frames !== state.frames) await loadFrames();
      state.form.update(await getJSON("/api/config"));
    }
    renderHealth(h);
    if (h.done_generation !== state.done) {
      const envelope = await getJSON("/api/result");
      state.done = envelope.done_generation;
      if (envelope.result) {
        renderSelection(envelope.result);
        renderTimings(envelope.result);
      }
    }
  } catch (err) {
    $("status").textContent = "disconnected";
    $("status").className = "badge bad";
  } finally {
    polling = false;
  }
}

async function main() {
  const [openapi, health] = await Promise.all([getJSON("/openapi.json"), getJSON("/api/health")]);
  state.form = new ConfigForm($("config-form"), openapi, changeConfig);
  await Promise.all([loadFrames(), loadDataList()]);
  if (health.scene) {
    $("scene-frame").src = "/scene/";
    $("scene-frame").hidden = false;
  } else {
    $("scene-missing").hidden = false;
    $("scene-link").hidden = true;
  }
  $("frame-prev").addEventListener("click", () => selectFrame(Math.max(0, Number($("frame-index").value) - 1)));
  $("frame-next").addEventListener("click", () =>
    selectFrame(Math.min(state.frames - 1, Number($("frame-index").value) + 1)));
  $("frame-index").addEventListener("change", () => selectFrame(Number($("frame-index").value)));
  $("upload-file").addEventListener("change", (e) => upload([...e.target.files]));
  $("upload-folder").addEventListener("change", (e) => upload([...e.target.files]));
  $("import-file").addEventListener("change", (e) => importFile(e.target.files[0]));
  $("export-node").addEventListener("input", exportLinks);
  for (const which of ["undo", "redo"]) {
    $(which).addEventListener("click", async () => {
      try { await sendJSON("POST", `/api/config/${which}`); } catch (err) { report(err, which); }
      poll();
    });
  }
  $("fit").addEventListener("click", fit);
  exportLinks();
  await poll();
  setInterval(poll, 1000);
  document.body.dataset.ready = "true";
}

main().catch((err) => showError(`dashboard: ${err.message || err}`));
