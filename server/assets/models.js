// The Models view: every model the server loaded, with the figures of its fit
// (`GET /v1/models`, and `GET /v1/models/{id}` for the constraints' names).

import { getJson } from "./api.js";
import { bytes, el, num, seconds } from "./format.js";

/** A two-column table of [label, value] rows. */
function figures(caption, rows) {
  const table = el("table", { class: "figures" }, el("caption", { text: caption }));
  for (const [label, value] of rows) {
    table.append(el("tr", {}, el("th", { scope: "row", text: label }), el("td", { text: String(value) })));
  }
  return table;
}

/** The card of one model. */
function card(m, detail) {
  const r = m.report || {};
  const c = m.config || {};
  const b = m.bytes || {};
  const total = Object.values(b).reduce((s, v) => s + v, 0);
  const kept = r.constraints_kept ?? m.constraints;
  const given = r.constraints_given ?? m.constraints;
  const section = el("article", { class: "model panel", "aria-labelledby": `model-${m.id}` },
    el("h3", { id: `model-${m.id}`, text: m.id }, ...(m.default ? [" ", el("span", { class: "badge", text: "default" })] : [])));
  const grid = el("div", { class: "cards" });
  grid.append(figures("Model", [
    ["File", m.file ?? "–"],
    ["Format version", m.format_version],
    ["Gamut", m.gamut],
    ["Field kind", c.field ?? "–"],
    ["Base grid", `${m.base_cells}³ cells`],
    ["Tree", `${m.nodes} nodes, ${m.leaves} leaves, ${m.vertices} vertices`],
    ["Leaves per depth", m.depth_histogram.join(" · ")],
  ]));
  grid.append(figures("Constraints", [
    ["Kept", `${kept} of ${given}`],
    ["Rejected", (r.rejected || []).length],
    ["Merged", (r.merged || []).length],
    ["Metamers", (r.metamers || []).length],
    ["8-bit collisions", (r.rounding_collisions || []).length],
    ["Worst stored", r.worst_representation ? `${r.worst_representation[0]}: ΔE76 ${num(r.worst_representation[1], 3)} under ${r.worst_representation[2]}` : "–"],
  ]));
  grid.append(figures("Memory", [
    ["Base coefficients", bytes(b.base_coefficients)],
    ["Constraint spectra", bytes(b.constraint_spectra)],
    ["Tree shape", bytes(b.tree_shape)],
    ["Cached spectra", bytes(b.cached_spectra)],
    ["Total", bytes(total)],
  ]));
  grid.append(figures("Fit settings", [
    ["Base depth", c.base_depth ?? "–"],
    ["Vertex threshold", c.fit?.threshold ?? "–"],
    ["Influence radius", c.influence !== undefined ? `${c.influence} (linear RGB, L∞)` : "–"],
    ["Coefficient threshold", c.coefficient_threshold !== undefined ? `ΔE76 ${c.coefficient_threshold}` : "–"],
    ["Coefficient cap", c.coefficient_cap ?? "–"],
    ["Max depth", c.max_depth ?? "–"],
  ]));
  grid.append(figures("Fit report", [
    ["Base vertices", r.base_vertices ?? "–"],
    ["Base worst distance", r.base_worst_distance !== undefined ? `${r.base_worst_distance.toExponential(2)} (linear RGB)` : "–"],
    ["Base failures", r.base_failures ?? "–"],
    ["Base rounds", r.base_rounds ?? "–"],
    ["Base fit time", seconds(r.base_seconds)],
    ["Total fit time", seconds(r.seconds)],
  ]));
  section.append(grid);
  if ((r.rejected || []).length) {
    const list = el("ul", {});
    for (const x of r.rejected) list.append(el("li", { text: `${x.name}: ${x.reason}` }));
    section.append(el("details", {}, el("summary", { text: `Rejected constraints (${r.rejected.length})` }), list));
  }
  if (detail.constraint_names?.length) {
    const names = el("p", { class: "names", text: detail.constraint_names.join(", ") });
    section.append(el("details", {}, el("summary", { text: `Constraint names (${detail.constraint_names.length})` }), names));
  }
  section.append(el("details", {}, el("summary", { text: "Fit settings and report as JSON" }),
    el("pre", { text: JSON.stringify({ config: c, report: r }, null, 2) })));
  return section;
}

let shown = false;

/** Fills `target` with one card per model (once). */
export async function showModels(models, target) {
  if (shown) return;
  shown = true;
  const details = await Promise.all(models.map((m) => getJson(`/v1/models/${encodeURIComponent(m.id)}`)));
  target.replaceChildren(...models.map((m, i) => card(m, details[i])));
}
