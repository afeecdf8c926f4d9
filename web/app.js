// The hemibake page: submit a scene, list every job the server holds (from any client),
// follow running jobs over their event streams, show previews, statistics and a 3-D view,
// download, cancel and delete. Everything goes through the public HTTP API.

import { Viewer, parseGlb } from "./viewer.js";

const $ = (id) => document.getElementById(id);
const FINISHED = new Set(["succeeded", "failed", "cancelled", "expired"]);
// A browser holds at most six connections to one host over HTTP/1.1; each event stream
// keeps one open, so at most this many are followed live (the rest are refreshed by polling).
const MAX_STREAMS = 3;
const POLL_MS = 2000;
const PREVIEW = { width: 512, height: 384 };

/** What a job was submitted as from this page (the server keeps no file names). */
const names = new Map(JSON.parse(sessionStorage.getItem("hemibake-names") || "[]"));
function rememberName(id, name) {
  names.set(id, name);
  sessionStorage.setItem("hemibake-names", JSON.stringify([...names]));
}

/** The bearer token a server started with --require-token (or off loopback) wants, kept
 *  for this tab only. With one, event streams are not used (EventSource cannot send a
 *  header): the list's polling keeps the cards current instead. */
let token = sessionStorage.getItem("hemibake-token") || "";

function withToken(options = {}) {
  if (!token) return options;
  return { ...options, headers: { ...(options.headers || {}), authorization: `Bearer ${token}` } };
}

/** Jobs shown: id → {status, element, parts, stream}. */
const jobs = new Map();
let viewer = null;
let viewing = null;

// ---- messages --------------------------------------------------------------------------

/** An API answer that was not a success, as its problem+json title and detail. */
class Problem extends Error {
  constructor(title, detail, status) {
    super(`${title}: ${detail}`);
    this.title = title;
    this.detail = detail;
    this.status = status;
  }
}

async function problemOf(response) {
  const text = await response.text();
  try {
    const body = JSON.parse(text);
    if (body && typeof body.title === "string") {
      return new Problem(body.title, body.detail || "", response.status);
    }
  } catch (_) {
    // not JSON: shown as text below
  }
  return new Problem(`${response.status} ${response.statusText}`, text.slice(0, 500), response.status);
}

/** fetch (with the token, if any), with any non-2xx answer thrown as a Problem; a 401
 *  also asks for the token. */
async function api(path, options) {
  let response;
  try {
    response = await fetch(path, withToken(options));
  } catch (e) {
    throw new Problem("The service does not answer", `${path}: ${e.message}`, 0);
  }
  if (response.status === 401) askForToken();
  if (!response.ok) throw await problemOf(response);
  return response;
}

function askForToken() {
  const panel = $("token-panel");
  if (!panel.hidden) return;
  panel.hidden = false;
  $("token").focus();
}

function setupToken() {
  $("token-form").addEventListener("submit", (e) => {
    e.preventDefault();
    token = $("token").value.trim();
    sessionStorage.setItem("hemibake-token", token);
    $("token").value = "";
    $("token-panel").hidden = true;
    say("info", "Token set", "it is sent with every request from this tab");
    refresh();
  });
}

/** A download or image the browser would fetch by itself, fetched with the token instead:
 *  a blob: URL of it. */
async function blobUrl(path) {
  const blob = await (await api(path)).blob();
  return URL.createObjectURL(blob);
}

/** A link that downloads `path`; with a token, through fetch. */
function downloadLink(path, filename, text) {
  const a = element("a", { href: path, download: filename, textContent: text });
  a.addEventListener("click", (e) => {
    if (!token) return;
    e.preventDefault();
    blobUrl(path)
      .then((url) => {
        const save = element("a", { href: url, download: filename });
        document.body.append(save);
        save.click();
        save.remove();
        setTimeout(() => URL.revokeObjectURL(url), 10000);
      })
      .catch(fail);
  });
  return a;
}

function say(kind, title, detail) {
  const box = $("message");
  box.className = kind;
  box.replaceChildren();
  const t = document.createElement("span");
  t.className = "title";
  t.textContent = title;
  box.append(t);
  if (detail) {
    const d = document.createElement("span");
    d.className = "detail";
    d.textContent = detail;
    box.append(d);
  }
}

function fail(e) {
  if (e instanceof Problem) say("error", e.title, e.detail);
  else say("error", "Something went wrong on this page", String(e && e.message ? e.message : e));
}

// ---- submitting ------------------------------------------------------------------------

let dropped = null;

function setupForm() {
  const input = $("scene");
  const drop = $("drop");
  input.addEventListener("change", () => { dropped = null; });
  // A file dropped outside the box must not replace the page.
  for (const type of ["dragover", "drop"]) {
    window.addEventListener(type, (e) => e.preventDefault());
  }
  drop.addEventListener("dragover", (e) => {
    e.preventDefault();
    drop.classList.add("over");
  });
  drop.addEventListener("dragleave", () => drop.classList.remove("over"));
  drop.addEventListener("drop", (e) => {
    e.preventDefault();
    drop.classList.remove("over");
    const files = e.dataTransfer ? [...e.dataTransfer.files] : [];
    if (!files.length) return;
    dropped = files;
    try {
      input.files = e.dataTransfer.files;
    } catch (_) {
      $("drop-hint").textContent = `Dropped: ${files.map((f) => f.name).join(", ")}`;
    }
  });
  $("submit-form").addEventListener("submit", (e) => {
    e.preventDefault();
    submit().catch(fail);
  });
}

/** The request body for the chosen files: a .glb or .gltf alone as itself; a .gltf with the
 *  files it names (its buffers and images beside it) as one multipart upload, the .gltf as
 *  the part named scene and each file it names as a part named by its URI. */
async function body(files) {
  const scenes = files.filter((f) => /\.(glb|gltf)$/i.test(f.name));
  if (scenes.length !== 1) {
    throw new Problem("Choose one scene",
      "Choose one .glb or .gltf file, with the files a .gltf names beside it if it has any.", 0);
  }
  const [scene] = scenes;
  const others = files.filter((f) => f !== scene);
  const gltf = scene.name.toLowerCase().endsWith(".gltf");
  if (!others.length || !gltf) {
    return { scene, body: scene, type: gltf ? "model/gltf+json" : "model/gltf-binary" };
  }
  let doc;
  try {
    doc = JSON.parse(await scene.text());
  } catch (e) {
    throw new Problem("Invalid scene", `${scene.name} is not JSON: ${e.message}`, 0);
  }
  const form = new FormData();
  form.append("scene", scene, scene.name);
  const uris = [...(doc.buffers || []), ...(doc.images || [])]
    .map((x) => x.uri)
    .filter((u) => typeof u === "string" && !u.startsWith("data:"));
  for (const uri of new Set(uris)) {
    let name = uri;
    try { name = decodeURIComponent(uri); } catch (_) { /* the server names a bad escape */ }
    const file = others.find((f) => f.name === name.split("/").pop());
    // A file not chosen is left out: the service's 422 names it.
    if (file) form.append(name, file, file.name);
  }
  return { scene, body: form, type: null };
}

async function submit() {
  const files = dropped || [...$("scene").files];
  if (!files.length) {
    say("error", "No scene chosen", "Choose a .glb or .gltf file, or drop one on the box.");
    $("scene").focus();
    return;
  }
  const { scene: file, body: payload, type } = await body(files);
  const query = new URLSearchParams();
  if ($("quality").value) query.set("quality", $("quality").value);
  for (const field of document.querySelectorAll("[data-param]")) {
    const value = field.value.trim();
    if (value) query.set(field.dataset.param, value);
  }
  const button = $("submit");
  button.disabled = true;
  try {
    // A FormData body sets its own multipart content type, with the boundary.
    const response = await api(`/v1/jobs?${query}`, {
      method: "POST",
      headers: type ? { "content-type": type } : {},
      body: payload,
    });
    const job = await response.json();
    rememberName(job.id, file.name);
    say("info", `Submitted ${file.name}`, `job ${job.id}`);
    await refresh();
  } finally {
    button.disabled = false;
  }
}

// ---- the job list ----------------------------------------------------------------------

const fmt = {
  seconds: (ms) => (ms >= 10000 ? `${(ms / 1000).toFixed(1)} s` : `${(ms / 1000).toFixed(2)} s`),
  count: (n) => (n === undefined || n === null ? "–" : Number(n).toLocaleString("en")),
  fraction: (f) => (f === undefined || f === null ? "–" : f.toExponential(2)),
  time: (t) => (t ? new Date(t).toLocaleTimeString() : "–"),
};

function element(tag, props = {}, ...children) {
  const e = document.createElement(tag);
  Object.assign(e, props);
  e.append(...children);
  return e;
}

function card(id) {
  const parts = {
    name: element("span", { className: "job-name" }),
    id: element("code", { textContent: id }),
    badge: element("span", { className: "badge" }),
    created: element("span", { className: "hint" }),
    preview: null,
    progress: element("progress", { max: 1 }),
    progressText: element("p", { className: "hint" }),
    facts: element("div", { className: "job-facts" }),
    actions: element("div", { className: "actions" }),
  };
  parts.progress.setAttribute("aria-label", `Progress of job ${id}`);
  const body = element("div", { className: "job-body" }, parts.facts);
  const li = element(
    "li",
    { className: "job" },
    element("div", { className: "job-head" }, parts.name, parts.id, parts.badge, parts.created),
    parts.progress,
    parts.progressText,
    body,
    parts.actions,
  );
  li.dataset.job = id;
  li.setAttribute("aria-label", `Job ${id}`);
  parts.body = body;
  return { element: li, parts };
}

/** How far a solve is, 0..1: the unshot power falls from 1 towards the tolerance, so on a
 *  log scale. */
function fractionDone(status) {
  const p = status.progress;
  const tolerance = status.params && status.params.tolerance;
  if (!p || p.unshot_fraction === undefined || p.unshot_fraction === null || !tolerance) return null;
  if (p.unshot_fraction <= 0) return 1;
  return Math.min(Math.max(Math.log(p.unshot_fraction) / Math.log(tolerance), 0), 1);
}

function facts(status) {
  const s = status.stats || {};
  const p = status.progress || {};
  const params = status.params || {};
  const rows = [];
  const row = (name, value) => rows.push(element("dt", { textContent: name }), element("dd", { textContent: value }));
  if (status.started_at && status.finished_at) {
    row("time", fmt.seconds(new Date(status.finished_at) - new Date(status.started_at)));
  }
  if (s.elements !== undefined) row("elements / patches", `${fmt.count(s.elements)} / ${fmt.count(s.patches)}`);
  if (s.shots !== undefined) row("shots", fmt.count(s.shots));
  if (status.cached) row("from the cache", `the result of job ${status.cached_from}`);
  if (FINISHED.has(status.status) && p.unshot_fraction !== undefined) {
    row("unshot (error bound)", `${fmt.fraction(p.unshot_fraction)} of the emitted power`);
  }
  if (status.stop) row("stopped", status.stop);
  row("parameters", [
    params.quality ? `quality ${params.quality}` : null,
    params.method,
    params.resolution ? `N = ${params.resolution}` : null,
    params.element_size !== undefined ? `element ${Number(params.element_size).toPrecision(3)}` : null,
    params.output,
  ].filter(Boolean).join(" · "));
  const parts = [element("dl", {}, ...rows)];
  if (status.error) {
    parts.push(element("p", { className: "job-error", textContent: `${status.error.title}: ${status.error.detail}` }));
  }
  if (status.plan) {
    const on = Object.entries(status.plan.effects || {}).filter(([, v]) => v).map(([k]) => k);
    parts.push(element(
      "details",
      {},
      element("summary", { textContent: `plan: ${on.join(", ") || "nothing to simulate"}` }),
      element("ul", { className: "notes" }, ...(status.plan.notes || []).map((n) => element("li", { textContent: n }))),
    ));
  }
  if (status.warnings && status.warnings.length) {
    parts.push(element(
      "details",
      {},
      element("summary", { textContent: `${status.warnings.length} warning(s)` }),
      element("ul", { className: "notes" }, ...status.warnings.map((w) => element("li", { textContent: typeof w === "string" ? w : JSON.stringify(w) }))),
    ));
  }
  return parts;
}

function actions(id, status) {
  const out = [];
  const done = FINISHED.has(status.status);
  const json = status.params && status.params.output === "json";
  const base = (names.get(id) || id).replace(/\.(glb|gltf)$/i, "");
  if (status.status === "succeeded") {
    if (!json) {
      out.push(element("button", {
        type: "button", className: "secondary", textContent: "View in 3-D",
        onclick: () => view(id).catch(fail),
      }));
    }
    out.push(downloadLink(
      status.links.result,
      json ? `${base}.json` : `${base}.baked.glb`,
      json ? "Download JSON" : "Download .glb",
    ));
    if (status.links.form_factors) {
      out.push(downloadLink(status.links.form_factors, `${base}.form-factors`, "Form factors"));
    }
  }
  const button = element("button", {
    type: "button",
    className: "secondary",
    textContent: done ? "Delete" : "Cancel",
    onclick: () => remove(id, done).catch(fail),
  });
  button.setAttribute("aria-label", `${done ? "Delete" : "Cancel"} job ${id}`);
  out.push(button);
  return out;
}

/** Shows `status` in its card (made if new); follows it live if it is still going. */
function show(status) {
  const id = status.id;
  let job = jobs.get(id);
  if (!job) {
    job = { ...card(id), stream: null, shown: "" };
    jobs.set(id, job);
  }
  job.status = status;
  const { parts } = job;
  parts.name.textContent = names.get(id) || "(submitted elsewhere)";
  parts.badge.textContent = status.status;
  parts.badge.className = `badge ${status.status}`;
  parts.created.textContent = `created ${fmt.time(status.created_at)}`;
  job.element.dataset.status = status.status;

  const going = !FINISHED.has(status.status);
  parts.progress.hidden = !going;
  const done = fractionDone(status);
  if (done === null) parts.progress.removeAttribute("value");
  else parts.progress.value = done;
  const p = status.progress;
  parts.progressText.hidden = !going;
  parts.progressText.textContent = p
    ? `${p.stage || status.status} · ${fmt.count(p.shots)} shots · unshot ${fmt.fraction(p.unshot_fraction)} · ${fmt.seconds(p.elapsed_ms || 0)}`
    : status.status;

  // The facts and buttons change with the state, not with every progress step.
  const key = `${status.status}|${status.finished_at || ""}`;
  if (job.shown !== key) {
    job.shown = key;
    parts.facts.replaceChildren(...facts(status));
    parts.actions.replaceChildren(...actions(id, status));
    if (status.status === "succeeded" && status.params.output !== "json" && !parts.preview) {
      const src = `/v1/jobs/${id}/preview.png?width=${PREVIEW.width}&height=${PREVIEW.height}`;
      parts.preview = element("img", {
        alt: `Preview of the bake of job ${id}`,
        width: PREVIEW.width / 2,
        height: PREVIEW.height / 2,
      });
      if (token) blobUrl(src).then((url) => { parts.preview.src = url; }).catch(fail);
      else parts.preview.src = src;
      parts.body.prepend(parts.preview);
    }
  }
  if (going) follow(job);
  return job;
}

/** Opens job's event stream if there is room: state and progress events update the card,
 *  the final status event replaces it and ends the stream. */
function follow(job) {
  const open = [...jobs.values()].filter((j) => j.stream).length;
  if (token || job.stream || open >= MAX_STREAMS) return;
  const id = job.status.id;
  const stream = new EventSource(`/v1/jobs/${id}/events`);
  job.stream = stream;
  stream.addEventListener("state", (e) => {
    const state = JSON.parse(e.data);
    show({ ...job.status, status: state.status });
  });
  stream.addEventListener("progress", (e) => {
    show({ ...job.status, progress: JSON.parse(e.data) });
  });
  stream.addEventListener("status", (e) => {
    unfollow(job);
    show(JSON.parse(e.data));
  });
  stream.addEventListener("error", () => {
    // EventSource reconnects by itself (resuming from Last-Event-ID) unless it gave up.
    if (stream.readyState === EventSource.CLOSED) unfollow(job);
  });
}

function unfollow(job) {
  if (job.stream) job.stream.close();
  job.stream = null;
}

function forget(id) {
  const job = jobs.get(id);
  if (!job) return;
  unfollow(job);
  job.element.remove();
  jobs.delete(id);
  if (viewing === id) {
    $("viewer-panel").hidden = true;
    viewing = null;
  }
}

async function remove(id, finished) {
  const job = jobs.get(id);
  if (finished && job) unfollow(job);
  await api(`/v1/jobs/${id}`, { method: "DELETE" });
  if (finished) {
    forget(id);
    say("info", "Deleted", `job ${id}`);
  } else {
    say("info", "Cancelled", `job ${id}`);
    await refresh();
  }
}

let unreachable = false;

/** Reads every job the server holds, newest first, and shows them. */
async function refresh() {
  let list;
  try {
    list = await (await api("/v1/jobs")).json();
  } catch (e) {
    if (!unreachable) fail(e);
    unreachable = true;
    return;
  }
  if (unreachable) {
    unreachable = false;
    say("info", "The service answers again", "");
  }
  const ids = new Set(list.map((s) => s.id));
  for (const id of [...jobs.keys()]) if (!ids.has(id)) forget(id);
  list.sort((a, b) => (a.created_at < b.created_at ? 1 : a.created_at > b.created_at ? -1 : 0));
  const ol = $("jobs");
  for (const status of list) {
    // A followed job's stream is fresher than the list.
    const known = jobs.get(status.id);
    const job = known && known.stream ? known : show(status);
    ol.append(job.element);
  }
  $("jobs-empty").hidden = list.length > 0;
}

// ---- the 3-D view ----------------------------------------------------------------------

async function view(id) {
  const panel = $("viewer-panel");
  panel.hidden = false;
  const canvas = $("viewer");
  if (!viewer) viewer = new Viewer(canvas);
  const width = Math.max(canvas.clientWidth, 1);
  const height = Math.max(canvas.clientHeight, 1);
  const [framing, glb] = await Promise.all([
    api(`/v1/jobs/${id}/camera?width=${Math.round(width)}&height=${Math.round(height)}`).then((r) => r.json()),
    api(`/v1/jobs/${id}/result`).then((r) => r.arrayBuffer()),
  ]);
  const scene = await parseGlb(glb);
  viewer.show(scene, framing);
  viewing = id;
  const from = framing.gltf_camera === null ? "a framed view" : `glTF camera ${framing.gltf_camera}`;
  $("viewer-caption").textContent = `${names.get(id) || "job"} ${id}: ${scene.triangles.toLocaleString("en")} triangles, from ${from}.`;
  canvas.dataset.job = id;
  canvas.dataset.triangles = String(scene.triangles);
  panel.scrollIntoView({ block: "nearest" });
  canvas.focus({ preventScroll: true });
}

// ---- start -----------------------------------------------------------------------------

setupToken();
setupForm();
refresh();
setInterval(refresh, POLL_MS);
