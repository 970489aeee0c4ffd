// The Jobs view (servers run with --jobs): submit a texture with the job's options
// (`POST /v1/jobs`), watch its state, stage, progress and ETA live (`GET /v1/jobs/{id}`), compare
// the re-lit previews side by side under a chosen light, see the ΔE2000 heat map, download the
// artifacts, cancel (`DELETE /v1/jobs/{id}`), and page through the list (`GET /v1/jobs`).
//
// For tests and for reading: <progress id="job-progress"> carries data-seen, every progress
// value it has shown for the selected job, in order.

import { ApiError, getJson, objectUrl, query, request } from "./api.js";
import { el, bytes, num, seconds } from "./format.js";

const $ = (id) => document.getElementById(id);
const PER_PAGE = 10;
const LIGHTS = ["FL11", "D65", "A", "F2", "LED-B3", "LED-RGB1", "LED-V1", "D50"];

/** `wood.F11.png` → `F11`; heat maps and other files → null. */
function previewLight(name) {
  if (!name.endsWith(".png") || name.includes(".delta-e2000-")) return null;
  const parts = name.split(".");
  return parts.length >= 3 ? parts[parts.length - 2] : null;
}

export class Jobs {
  constructor(status) {
    this.status = status;
    this.ready = false;
    this.available = true;
    this.page = 1;
    this.total = 0;
    this.selected = null;
    this.seen = [];
    this.images = new Map();
    this.visible = false;
    this.timer = null;
  }

  async show(models) {
    if (!this.ready) {
      this.ready = true;
      $("job-model").replaceChildren(...models.map((m) => el("option", { value: m.id, text: m.id })));
      $("job-heatmap").replaceChildren(...LIGHTS.map((l) => el("option", { value: l, text: l })));
      $("job-form").addEventListener("submit", (e) => { e.preventDefault(); this.submit(); });
      $("job-prev").addEventListener("click", () => { this.page = Math.max(1, this.page - 1); this.refresh(); });
      $("job-next").addEventListener("click", () => { this.page += 1; this.refresh(); });
      $("job-light").addEventListener("change", () => this.showPreviews());
    }
    await this.refresh();
  }

  /** Polls while the view is shown. */
  setVisible(on) {
    this.visible = on;
    if (on && !this.timer) this.tick();
  }

  async tick() {
    this.timer = null;
    if (!this.visible || !this.available) return;
    await this.refresh();
    const busy = this.running || (this.selected && !this.selectedDone);
    this.timer = setTimeout(() => this.tick(), busy ? 250 : 2000);
  }

  /** Whether this server runs the job API: its OpenAPI document lists /v1/jobs only then. */
  async jobsOn() {
    if (this.checked === undefined) {
      const doc = await getJson("/openapi.json");
      this.checked = Boolean(doc.paths?.["/v1/jobs"]);
    }
    return this.checked;
  }

  off() {
    this.available = false;
    $("jobs-off").hidden = false;
    $("jobs-on").hidden = true;
  }

  async refresh() {
    let list;
    try {
      if (!(await this.jobsOn())) return this.off();
      list = await getJson(`/v1/jobs?${query({ page: this.page, per_page: PER_PAGE })}`);
    } catch (e) {
      if (e instanceof ApiError && e.status === 404) return this.off();
      this.status(`Jobs: ${e.message}`, true);
      return;
    }
    const pages = Math.max(1, Math.ceil(list.total / PER_PAGE));
    if (this.page > pages) { this.page = pages; return this.refresh(); }
    this.total = list.total;
    this.running = list.jobs.some((j) => !["done", "failed", "cancelled"].includes(j.state));
    $("job-page").textContent = `Page ${list.page} of ${pages} (${list.total} job${list.total === 1 ? "" : "s"})`;
    $("job-prev").disabled = list.page <= 1;
    $("job-next").disabled = list.page >= pages;
    // The rows are rebuilt on every poll: a focused button keeps the focus (keyboard users).
    const focused = document.activeElement?.dataset?.focusKey;
    $("job-table").tBodies[0].replaceChildren(...list.jobs.map((j) => this.row(j)));
    if (focused) document.querySelector(`[data-focus-key="${CSS.escape(focused)}"]`)?.focus();
    if (this.selected) {
      const j = list.jobs.find((x) => x.id === this.selected) || await getJson(`/v1/jobs/${encodeURIComponent(this.selected)}`).catch(() => null);
      if (j) this.detail(j);
    }
  }

  row(j) {
    const finished = ["done", "failed", "cancelled"].includes(j.state);
    const view = el("button", { type: "button", text: "Show", "aria-label": `Show job ${j.name}`, "data-focus-key": `show-${j.id}` });
    view.addEventListener("click", () => this.select(j));
    const actions = el("td", {}, view);
    if (!finished) {
      const cancel = el("button", { type: "button", text: "Cancel", "aria-label": `Cancel job ${j.name}`, "data-focus-key": `cancel-${j.id}` });
      cancel.addEventListener("click", () => this.cancel(j.id));
      actions.append(" ", cancel);
    }
    const bar = el("progress", { max: "1", value: String(j.progress), "aria-label": `Progress of ${j.name}` });
    return el("tr", { "data-job": j.id, class: j.id === this.selected ? "selected" : "" },
      el("td", { text: j.name }),
      el("td", {}, el("span", { class: `state ${j.state}`, text: j.state })),
      el("td", {}, bar, ` ${Math.round(j.progress * 100)} %`),
      el("td", { text: j.stage ? `${j.stage} ${Math.round((j.stage_fraction ?? 0) * 100)} %` : "–" }),
      el("td", { text: j.eta_s !== undefined && j.eta_s !== null ? seconds(j.eta_s) : "–" }),
      el("td", { text: new Date(j.timings.created_ms).toLocaleTimeString() }),
      actions);
  }

  async submit() {
    const file = $("job-file").files?.[0];
    if (!file) { this.status("Choose a texture file first", true); return; }
    const outputs = ["exr", "previews", "heatmap"].filter((o) => $(`job-out-${o}`).checked);
    const q = query({
      model: $("job-model").value,
      encoding: $("job-encoding").value,
      outputs: outputs.join(","),
      previews: outputs.includes("previews") ? $("job-previews").value.trim() : "",
      heatmap: outputs.includes("heatmap") ? $("job-heatmap").value : "",
      wavelengths: $("job-wavelengths").value.trim(),
      compression: $("job-compression").value,
      half: $("job-half").checked,
      tiled: $("job-tiled").checked,
      name: file.name,
    });
    $("job-submit").disabled = true;
    try {
      const res = await request(`/v1/jobs?${q}`, { method: "POST", body: file, headers: { "Content-Type": "application/octet-stream" } });
      const sub = await res.json();
      this.status(`Submitted ${file.name} as job ${sub.id}`);
      this.page = 1;
      this.select({ id: sub.id });
      this.setVisible(this.visible);
    } catch (e) {
      this.status(`Submission refused: ${e.message}`, true);
    } finally {
      $("job-submit").disabled = false;
    }
  }

  async cancel(id) {
    try {
      const res = await request(`/v1/jobs/${encodeURIComponent(id)}`, { method: "DELETE" });
      // 204: the job had finished first, and the DELETE removed it.
      this.status(res.status === 204 ? `Job ${id} had finished; removed it` : `Cancelled job ${id}`);
    } catch (e) {
      this.status(`Cancel: ${e.message}`, true);
    }
    this.refresh();
  }

  select(j) {
    if (this.selected !== j.id) {
      this.selected = j.id;
      this.selectedDone = false;
      this.seen = [];
      for (const url of this.images.values()) URL.revokeObjectURL(url);
      this.images.clear();
      $("job-previews-box").hidden = true;
      $("job-artifacts").replaceChildren();
      $("job-progress").dataset.seen = "[]";
    }
    $("job-detail").hidden = false;
    if (j.state) this.detail(j);
    this.refresh();
  }

  /** The selected job's state, progress, previews and artifacts. */
  async detail(j) {
    $("job-detail-h").textContent = `Job ${j.name} (${j.id})`;
    const bar = $("job-progress");
    bar.value = j.progress;
    if (this.seen[this.seen.length - 1] !== j.progress) this.seen.push(j.progress);
    bar.dataset.seen = JSON.stringify(this.seen);
    bar.dataset.state = j.state;
    const eta = j.eta_s !== undefined && j.eta_s !== null ? `, about ${seconds(j.eta_s)} left` : "";
    const stage = j.stage ? `, ${j.stage} ${Math.round((j.stage_fraction ?? 0) * 100)} %` : "";
    $("job-progress-text").textContent = `${j.state}: ${num(j.progress * 100, 1)} %${stage}${eta}`;
    $("job-error").hidden = !j.error;
    $("job-error").textContent = j.error || "";
    if (j.state !== "done" || this.selectedDone) return;
    this.selectedDone = true;
    $("job-report").textContent = JSON.stringify({ report: j.report, timings: j.timings }, null, 2);
    $("job-artifacts").replaceChildren(...j.artifacts.map((a) => {
      const b = el("button", { type: "button", class: "link", text: `${a.name} (${bytes(a.bytes)}, ${a.content_type})`, "aria-label": `Download ${a.name}` });
      b.addEventListener("click", () => this.download(a));
      return el("li", {}, b);
    }));
    this.artifacts = j.artifacts;
    const previews = j.artifacts.filter((a) => previewLight(a.name));
    const heat = j.artifacts.find((a) => a.name.includes(".delta-e2000-"));
    if (!previews.length && !heat) return;
    const light = $("job-light");
    light.replaceChildren(...previews.map((a, i) => el("option", { value: a.name, text: previewLight(a.name), selected: i === 1 })));
    try {
      for (const a of [...previews, ...(heat ? [heat] : [])]) this.images.set(a.name, await objectUrl(a.url));
    } catch (e) {
      this.status(`Previews: ${e.message}`, true);
      return;
    }
    if (heat) {
      $("job-heat").src = this.images.get(heat.name);
      $("job-heat").alt = `ΔE2000 heat map: ${heat.name}`;
      $("job-heat-cap").textContent = `ΔE2000 heat map (${heat.name.split(".delta-e2000-")[1].replace(".png", "")} against the sigmoid baseline)`;
      $("job-heat-fig").hidden = false;
    }
    $("job-previews-box").hidden = false;
    this.showPreviews();
  }

  /** The first preview on the left, the chosen light's on the right. */
  showPreviews() {
    const previews = (this.artifacts || []).filter((a) => previewLight(a.name));
    if (!previews.length) return;
    const left = previews[0];
    const right = previews.find((a) => a.name === $("job-light").value) || previews[0];
    for (const [side, a] of [["left", left], ["right", right]]) {
      const img = $(`job-${side}`);
      img.src = this.images.get(a.name) || "";
      img.alt = `Preview under ${previewLight(a.name)}`;
      img.dataset.artifact = a.name;
      $(`job-${side}-cap`).textContent = `Under ${previewLight(a.name)}`;
    }
  }

  async download(a) {
    try {
      const url = this.images.get(a.name) || await objectUrl(a.url);
      const link = el("a", { href: url, download: a.name });
      document.body.append(link);
      link.click();
      link.remove();
    } catch (e) {
      this.status(`Download: ${e.message}`, true);
    }
  }
}
