// The Explorer view: one colour (picker, hex, sRGB or linear numbers, a constraint of the model,
// or a pixel of a dropped image), its spectrum by this model, by the sigmoid baseline and (near
// a constraint) the constraint's own, its colour under a few lights with the ΔE2000 between the
// methods (`GET /v1/models/{id}/compare`), and its metamer mismatch region under a second light
// (`GET /v1/models/{id}/mismatch`). Every number comes from the API; the page only draws.
//
// For tests and for reading: the plotted spectra are in <output id="ex-plotted"> as JSON, the
// region's plotted points in <output id="ex-mismatch-data">; each carries data-query, the query
// string it answers.

import uPlot from "./vendor/uPlot.esm.js";
import { getJson, query } from "./api.js";
import { el, hex, num, srgbDecode, srgbEncode } from "./format.js";

/** The lights offered, the ones compared at first, and the mismatch region's default. */
const LIGHTS = ["D65", "D50", "A", "F2", "F11", "LED-B3", "LED-RGB1", "LED-V1"];
const FIRST_LIGHTS = ["D65", "F11", "LED-B3", "A"];
const MISMATCH_LIGHT = "F11";
const DIRECTIONS = 200;

const METHOD_LOOK = {
  model: { label: "This model", stroke: "#1d4ed8", width: 2.5 },
  sigmoid: { label: "Sigmoid baseline", stroke: "#c2410c", width: 2, dash: [6, 4] },
  // Drawn first and wide, so where the model reproduces it the model's line lies on it.
  constraint: { label: "Constraint (stored)", stroke: "rgba(4, 120, 87, 0.45)", width: 7 },
};

const $ = (id) => document.getElementById(id);

/** The convex hull of 2-D points (Andrew's monotone chain), closed: the region's outline. */
function hull(points) {
  const p = [...points].sort((u, v) => u[0] - v[0] || u[1] - v[1]);
  if (p.length < 3) return p;
  const cross = (o, a, b) => (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0]);
  const half = (list) => {
    const out = [];
    for (const q of list) {
      while (out.length >= 2 && cross(out[out.length - 2], out[out.length - 1], q) <= 0) out.pop();
      out.push(q);
    }
    out.pop();
    return out;
  };
  const h = [...half(p), ...half([...p].reverse())];
  return [...h, h[0]];
}

export class Explorer {
  constructor(status) {
    this.status = status;
    this.models = null;
    this.details = new Map();
    this.colour = { encoding: "srgb8", rgb: [180, 80, 60] };
    this.plot = null;
    this.regionPlot = null;
    this.pending = 0;
    this.image = null;
    this.cursor = [0, 0];
  }

  /** Sets the view up once, then shows the current colour. */
  async show(models) {
    if (this.models) return;
    this.models = models;
    const select = $("ex-model");
    select.replaceChildren(...models.map((m) => el("option", { value: m.id, text: `${m.id} (${m.gamut})` })));
    const lights = $("ex-lights");
    for (const name of LIGHTS) {
      const id = `ex-light-${name}`;
      lights.append(el("label", { for: id },
        el("input", { type: "checkbox", id, value: name, checked: FIRST_LIGHTS.includes(name) }),
        ` ${name}`));
    }
    $("ex-mismatch-light").replaceChildren(...LIGHTS.filter((l) => l !== "D65")
      .map((l) => el("option", { value: l, text: l, selected: l === MISMATCH_LIGHT })));
    this.wire();
    await this.loadConstraints();
    this.fill();
    await this.update();
  }

  wire() {
    $("colour-form").addEventListener("submit", (e) => { e.preventDefault(); this.fromNumbers("srgb"); });
    $("ex-model").addEventListener("change", async () => { await this.loadConstraints(); this.update(); });
    $("ex-picker").addEventListener("input", () => this.fromHex($("ex-picker").value));
    $("ex-hex").addEventListener("change", () => this.fromHex($("ex-hex").value));
    for (const c of "rgb") {
      $(`ex-srgb-${c}`).addEventListener("change", () => this.fromNumbers("srgb"));
      $(`ex-lin-${c}`).addEventListener("change", () => this.fromNumbers("linear"));
    }
    $("ex-lights").addEventListener("change", () => this.update());
    $("ex-mismatch-light").addEventListener("change", () => this.update());
    $("ex-constraint-pick").addEventListener("change", () => this.fromConstraint());
    $("ex-image").addEventListener("change", () => {
      const f = $("ex-image").files?.[0];
      if (f) this.loadImage(f);
    });
    const canvas = $("ex-canvas");
    canvas.addEventListener("click", (e) => {
      const r = canvas.getBoundingClientRect();
      const x = Math.floor((e.clientX - r.left) * canvas.width / r.width);
      const y = Math.floor((e.clientY - r.top) * canvas.height / r.height);
      this.pick(x, y);
    });
    canvas.addEventListener("keydown", (e) => {
      const step = e.shiftKey ? 10 : 1;
      const moves = { ArrowLeft: [-step, 0], ArrowRight: [step, 0], ArrowUp: [0, -step], ArrowDown: [0, step] };
      if (moves[e.key]) {
        e.preventDefault();
        const [dx, dy] = moves[e.key];
        this.cursor = [Math.min(Math.max(this.cursor[0] + dx, 0), canvas.width - 1), Math.min(Math.max(this.cursor[1] + dy, 0), canvas.height - 1)];
        this.status(`Pixel (${this.cursor[0]}, ${this.cursor[1]}): Enter picks it`);
      } else if (e.key === "Enter" || e.key === " ") {
        e.preventDefault();
        this.pick(...this.cursor);
      }
    });
    window.addEventListener("resize", () => this.resize());
  }

  async loadConstraints() {
    const id = $("ex-model").value;
    if (!this.details.has(id)) this.details.set(id, await getJson(`/v1/models/${encodeURIComponent(id)}`));
    const d = this.details.get(id);
    const names = d.constraint_names || [];
    $("ex-constraint-pick").replaceChildren(el("option", { value: "", text: names.length ? "— choose —" : "none in this model" }),
      ...names.map((n, i) => el("option", { value: String(i), text: n })));
  }

  /** Writes the current colour into every input (in each one's own form). */
  fill() {
    const { encoding, rgb } = this.colour;
    let lin, enc;
    if (encoding === "linear") { lin = rgb; enc = rgb.map(srgbEncode); }
    else if (encoding === "srgb") { enc = rgb; lin = rgb.map(srgbDecode); }
    else { enc = rgb.map((v) => v / 255); lin = enc.map(srgbDecode); }
    const bytes = enc.map((v) => Math.round(Math.min(Math.max(v, 0), 1) * 255));
    $("ex-picker").value = hex(bytes);
    $("ex-hex").value = hex(bytes);
    [..."rgb"].forEach((c, i) => {
      $(`ex-srgb-${c}`).value = enc[i].toFixed(4);
      $(`ex-lin-${c}`).value = lin[i].toFixed(4);
    });
  }

  set(encoding, rgb) {
    this.colour = { encoding, rgb };
    this.fill();
    this.update();
  }

  fromHex(text) {
    const m = /^#?([0-9a-f]{2})([0-9a-f]{2})([0-9a-f]{2})$/i.exec(text.trim());
    if (!m) { this.status(`"${text}" is not a hex colour like #b4503c`, true); return; }
    this.set("srgb8", [m[1], m[2], m[3]].map((h) => parseInt(h, 16)));
  }

  fromNumbers(kind) {
    const prefix = kind === "linear" ? "ex-lin" : "ex-srgb";
    const rgb = [..."rgb"].map((c) => Number($(`${prefix}-${c}`).value));
    if (rgb.some((v) => !Number.isFinite(v) || v < 0 || v > 1)) {
      this.status(`${kind} values must be numbers in [0, 1]`, true);
      return;
    }
    this.set(kind, rgb);
  }

  fromConstraint() {
    const k = $("ex-constraint-pick").value;
    const d = this.details.get($("ex-model").value);
    if (k === "" || !d?.constraint_rgb?.[k]) return;
    this.set("linear", d.constraint_rgb[k]);
  }

  /** Shows a dropped or chosen image; a click (or Enter) on a pixel takes its colour. */
  async loadImage(file) {
    const bitmap = await createImageBitmap(file);
    const canvas = $("ex-canvas");
    canvas.width = bitmap.width;
    canvas.height = bitmap.height;
    const ctx = canvas.getContext("2d", { willReadFrequently: true });
    ctx.drawImage(bitmap, 0, 0);
    canvas.hidden = false;
    this.cursor = [Math.floor(bitmap.width / 2), Math.floor(bitmap.height / 2)];
    this.status(`${file.name}: ${bitmap.width} × ${bitmap.height} px; click a pixel (or focus the image, move with the arrows, Enter)`);
  }

  pick(x, y) {
    const canvas = $("ex-canvas");
    const [r, g, b] = canvas.getContext("2d", { willReadFrequently: true }).getImageData(x, y, 1, 1).data;
    this.cursor = [x, y];
    this.status(`Pixel (${x}, ${y}): ${hex([r, g, b])}`);
    this.set("srgb8", [r, g, b]);
  }

  lights() {
    return [...$("ex-lights").querySelectorAll("input:checked")].map((i) => i.value);
  }

  /** Asks the API for the current colour and draws the answers (the latest query wins). */
  async update() {
    const id = $("ex-model").value;
    const rgb = this.colour.rgb.map((v) => (this.colour.encoding === "srgb8" ? String(v) : String(+v.toFixed(8)))).join(",");
    const lights = this.lights();
    const colour = { rgb, encoding: this.colour.encoding };
    const cq = query({ ...colour, illuminants: (lights.length ? lights : ["D65"]).join(",") });
    const mq = query({ ...colour, illuminant: $("ex-mismatch-light").value, directions: DIRECTIONS });
    const ticket = ++this.pending;
    const base = `/v1/models/${encodeURIComponent(id)}`;
    // The two answers are drawn independently: a colour no reflectance has gets its spectra
    // and the reason it has no region.
    const [cmp, region] = await Promise.allSettled([getJson(`${base}/compare?${cq}`), getJson(`${base}/mismatch?${mq}`)]);
    if (ticket !== this.pending) return;
    if (cmp.status === "fulfilled") {
      this.drawSpectra(cmp.value, cq);
      this.drawSwatches(cmp.value);
      this.status(`${id}: ${rgb} (${this.colour.encoding})`);
    } else {
      this.status(`Explorer: ${cmp.reason.message}`, true);
    }
    if (region.status === "fulfilled") {
      this.drawRegion(region.value, mq);
    } else {
      this.regionPlot?.destroy();
      this.regionPlot = null;
      $("ex-lrange").replaceChildren();
      $("ex-mismatch-note").textContent = `No mismatch region: ${region.reason.message}`;
    }
  }

  drawSpectra(cmp, q) {
    const near = cmp.constraint;
    $("ex-constraint").textContent = near
      ? `Near constraint ${near.name}: ${near.in_leaf ? "in its leaf" : "within its support"} (distance ${num(near.distance, 4)} of radius ${num(near.radius, 4)}, linear RGB, L∞).`
      : "No constraint's neighbourhood holds this colour.";
    const spectra = [...cmp.spectra].sort((a, b) => (b.method === "constraint") - (a.method === "constraint"));
    const methods = spectra.map((s) => s.method);
    const data = [cmp.wavelengths, ...spectra.map((s) => s.spectrum)];
    const out = $("ex-plotted");
    out.value = JSON.stringify({ model: cmp.model, rgb_linear: cmp.rgb_linear, wavelengths: data[0], spectra: Object.fromEntries(methods.map((m, i) => [m, data[i + 1]])) });
    out.dataset.query = q;
    const box = $("ex-plot");
    const key = methods.join(",");
    if (this.plot && this.plotKey === key) {
      this.plot.setData(data);
    } else {
      this.plot?.destroy();
      this.plotKey = key;
      this.plot = new uPlot({
        width: box.clientWidth || 600, height: 260,
        scales: { x: { time: false }, y: { range: [0, 1] } },
        axes: [{ label: "Wavelength (nm)" }, { label: "Reflectance (0–1)", size: 60 }],
        series: [{ label: "λ (nm)" }, ...methods.map((m) => ({ label: METHOD_LOOK[m].label, stroke: METHOD_LOOK[m].stroke, width: METHOD_LOOK[m].width, dash: METHOD_LOOK[m].dash, value: (u, v) => num(v, 4) }))],
      }, data, box);
    }
  }

  drawSwatches(cmp) {
    const methods = cmp.spectra.map((s) => s.method);
    const table = $("ex-swatches");
    const pairs = cmp.lights[0]?.differences.map((d) => [d.a, d.b]) || [];
    const head = el("tr", {}, el("th", { scope: "col", text: "Light" }),
      ...methods.map((m) => el("th", { scope: "col", text: METHOD_LOOK[m].label })),
      ...pairs.map(([a, b]) => el("th", { scope: "col", text: `ΔE2000 ${a}–${b}` })));
    const rows = cmp.lights.map((light) => {
      const cells = light.swatches.map((s) => {
        const chip = el("span", { class: "chip", role: "img", "aria-label": `${s.method} under ${light.illuminant}` });
        chip.style.backgroundColor = `rgb(${s.srgb.map((v) => (v * 255).toFixed(1)).join(" ")})`;
        const lab = `L* ${num(s.lab.l, 1)} a* ${num(s.lab.a, 1)} b* ${num(s.lab.b, 1)}${s.clipped ? " (clipped)" : ""}`;
        return el("td", {}, chip, el("span", { class: "lab", text: lab }));
      });
      const des = light.differences.map((d) => el("td", { class: "num", text: num(d.delta_e2000, 2) }));
      return el("tr", {}, el("th", { scope: "row", text: light.illuminant }), ...cells, ...des);
    });
    table.replaceChildren(el("thead", {}, head), el("tbody", {}, ...rows));
  }

  drawRegion(region, q) {
    const pts = region.boundary.map((p) => [p.lab.a, p.lab.b]);
    const outline = hull(pts);
    const answer = [region.answer.lab.a, region.answer.lab.b];
    const sig = [region.sigmoid.lab.a, region.sigmoid.lab.b];
    const all = [...pts, answer, sig];
    const lo = [Math.min(...all.map((p) => p[0])), Math.min(...all.map((p) => p[1]))];
    const hi = [Math.max(...all.map((p) => p[0])), Math.max(...all.map((p) => p[1]))];
    const span = Math.max(hi[0] - lo[0], hi[1] - lo[1], 1) * 0.55;
    const mid = [(lo[0] + hi[0]) / 2, (lo[1] + hi[1]) / 2];
    const data = [null,
      [outline.map((p) => p[0]), outline.map((p) => p[1])],
      [pts.map((p) => p[0]), pts.map((p) => p[1])],
      [[answer[0]], [answer[1]]],
      [[sig[0]], [sig[1]]]];
    const out = $("ex-mismatch-data");
    out.value = JSON.stringify({ illuminant: region.illuminant, outline, boundary: pts, answer: region.answer.lab, sigmoid: region.sigmoid.lab, extent: region.extent });
    out.dataset.query = q;
    $("ex-mismatch-note").textContent = `Under ${region.illuminant}: ${region.directions} directions; L* ${num(region.extent.l[0], 1)}–${num(region.extent.l[1], 1)}, a* ${num(region.extent.a[0], 1)}–${num(region.extent.a[1], 1)}, b* ${num(region.extent.b[0], 1)}–${num(region.extent.b[1], 1)}. This model's answer is ${region.answer.inside ? "inside" : "outside"}, the sigmoid's ${region.sigmoid.inside ? "inside" : "outside"}.`;
    const box = $("ex-mismatch-plot");
    this.regionPlot?.destroy();
    const facets = [{ scale: "x", auto: false }, { scale: "y", auto: false }];
    const dot = (label, stroke, size) => ({ label, stroke, fill: stroke, facets, paths: uPlot.paths.points(), points: { show: false, size, width: 1 } });
    this.regionPlot = new uPlot({
      mode: 2,
      width: Math.min(box.clientWidth || 420, 460), height: 360,
      legend: { live: false },
      cursor: { show: false },
      scales: { x: { time: false, auto: false, range: [mid[0] - span, mid[0] + span] }, y: { auto: false, range: [mid[1] - span, mid[1] + span] } },
      axes: [{ scale: "x", label: "a*" }, { scale: "y", label: "b*" }],
      series: [null,
        { label: "Region outline", stroke: "#64748b", fill: "rgba(100,116,139,0.15)", width: 1.5, facets, paths: uPlot.paths.linear(), points: { show: false } },
        { ...dot("Boundary points", "#94a3b8", 3) },
        dot("This model", METHOD_LOOK.model.stroke, 11),
        dot("Sigmoid baseline", METHOD_LOOK.sigmoid.stroke, 11)],
    }, data, box);
    this.drawLRange(region);
  }

  /** The region's L* range on a 0–100 bar, with the two answers marked. */
  drawLRange(region) {
    const bar = $("ex-lrange");
    const [l0, l1] = region.extent.l;
    const track = el("div", { class: "track" });
    const range = el("div", { class: "range" });
    range.style.bottom = `${l0}%`;
    range.style.height = `${Math.max(l1 - l0, 0.3)}%`;
    track.append(range);
    for (const [name, p] of [["model", region.answer], ["sigmoid", region.sigmoid]]) {
      const mark = el("div", { class: `mark ${name}`, title: `${METHOD_LOOK[name].label}: L* ${num(p.lab.l, 1)}` });
      mark.style.bottom = `${p.lab.l}%`;
      track.append(mark);
    }
    bar.replaceChildren(el("span", { class: "axis", text: "L* 100" }), track, el("span", { class: "axis", text: "0" }),
      el("span", { class: "caption", text: `L* ${num(l0, 1)}–${num(l1, 1)}` }));
  }

  resize() {
    const box = $("ex-plot");
    if (this.plot && box.clientWidth) this.plot.setSize({ width: box.clientWidth, height: 260 });
  }
}
