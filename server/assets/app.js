// The page: three views (Models, Explorer, Jobs) switched by tabs (click, Enter/Space, or the
// arrow keys on the tab list) and by the URL's fragment (#models, #explorer, #jobs).

import { getJson } from "./api.js";
import { showModels } from "./models.js";
import { Explorer } from "./explorer.js";
import { Jobs } from "./jobs.js";

const VIEWS = ["models", "explorer", "jobs"];

/** Writes a line to the status bar (read out by screen readers). */
export function status(text, isError = false) {
  const s = document.getElementById("status");
  s.textContent = text;
  s.classList.toggle("error", isError);
}

let models = null;
const explorer = new Explorer(status);
const jobs = new Jobs(status);

/** The models listing, fetched once. */
async function loadModels() {
  if (!models) models = (await getJson("/v1/models")).models;
  return models;
}

async function show(name, focusTab = false) {
  if (!VIEWS.includes(name)) name = "models";
  for (const v of VIEWS) {
    const tab = document.getElementById(`tab-${v}`);
    const panel = document.getElementById(`view-${v}`);
    const on = v === name;
    tab.setAttribute("aria-selected", String(on));
    panel.hidden = !on;
  }
  if (focusTab) document.getElementById(`tab-${name}`).focus();
  if (location.hash !== `#${name}`) history.replaceState(null, "", `#${name}`);
  try {
    const list = await loadModels();
    if (name === "models") await showModels(list, document.getElementById("models-list"));
    if (name === "explorer") await explorer.show(list);
    if (name === "jobs") await jobs.show(list);
    jobs.setVisible(name === "jobs");
  } catch (e) {
    status(`Could not load the ${name} view: ${e.message}`, true);
  }
}

const tabs = document.getElementById("tabs");
for (const v of VIEWS) {
  document.getElementById(`tab-${v}`).addEventListener("click", () => show(v));
}
tabs.addEventListener("keydown", (event) => {
  const current = VIEWS.findIndex((v) => document.getElementById(`tab-${v}`) === document.activeElement);
  if (current < 0) return;
  let next = null;
  if (event.key === "ArrowRight") next = (current + 1) % VIEWS.length;
  if (event.key === "ArrowLeft") next = (current + VIEWS.length - 1) % VIEWS.length;
  if (event.key === "Home") next = 0;
  if (event.key === "End") next = VIEWS.length - 1;
  if (next !== null) {
    event.preventDefault();
    show(VIEWS[next], true);
  }
});
window.addEventListener("hashchange", () => show(location.hash.slice(1)));
document.addEventListener("dragover", (event) => event.preventDefault());
document.addEventListener("drop", (event) => {
  event.preventDefault();
  const file = event.dataTransfer?.files?.[0];
  if (file && file.type.startsWith("image/")) {
    show("explorer").then(() => explorer.loadImage(file));
  }
});

show(location.hash.slice(1) || "models");
