// A run's matrices (a linearisation: A, B, C, D per system) as something a student can read: a
// heatmap of each matrix, the eigenvalues with the states that make each mode, the full numbers in a
// box that scrolls on its own (a 31x31 table never sets the page's height) and the downloads.
import { h, append, clear, uniqueId } from "../dom.js";
import { fmt } from "../format.js";
import { drawHeatmap } from "../plots.js";
import { downloadLink } from "../download.js";

const LETTERS = ["A", "B", "C", "D"];

/** [{system, matrices: {A, B, ...} | null, single: matrix | null}] in the run's order. */
export function matrixGroups(matrices) {
  const groups = new Map();
  for (const m of matrices || []) {
    const [letter, ...rest] = String(m.name).split(":");
    const system = rest.join(":");
    if (LETTERS.includes(letter)) {
      if (!groups.has(`ss:${system}`)) groups.set(`ss:${system}`, { system, matrices: {} });
      groups.get(`ss:${system}`).matrices[letter] = m;
    } else groups.set(`m:${m.name}`, { system: null, single: m });
  }
  // a group without all four is not a state space: its matrices stand alone
  const out = [];
  for (const g of groups.values()) {
    if (g.single || LETTERS.every((l) => g.matrices[l])) out.push(g);
    else for (const m of Object.values(g.matrices)) out.push({ system: null, single: m });
  }
  return out;
}

function slug(s) { return String(s).replace(/[^A-Za-z0-9]+/g, "-").replace(/^-|-$/g, "") || "ss"; }

/** The server's file name of one system's dslin.mat (backend/results.py dslin_stem). */
export function dslinStem(system) {
  const s = String(system || "").replace(/[^A-Za-z0-9._-]/g, "_").replace(/^_+|_+$/g, "");
  return s ? `dslin_${s}` : "dslin";
}

const dl = (href, text, testid) => downloadLink(href, text, { testid });

/** "−0.52 ± 3.1i" */
function complexText(e) {
  if (!e.imag) return fmt(e.real);
  return `${fmt(e.real)} ± ${fmt(e.imag)}i`;
}

function eigenTable(eigen, title) {
  return h("div.table-wrap.eigen-wrap", { tabindex: "0", role: "region", "aria-label": `Eigenvalues, ${title}` },
    h("table.data.eigen", { dataset: { testid: "eigenvalues" } },
      h("thead", h("tr", h("th.num", { scope: "col" }, "Eigenvalue ", h("span.unit", "[1/s]")),
        h("th.num", { scope: "col" }, "Damping ", h("span.unit", "[–]")),
        h("th.num", { scope: "col" }, "Natural frequency ", h("span.unit", "[rad/s]")),
        h("th", { scope: "col" }, "Dominant states"))),
      h("tbody", eigen.map((e) => h("tr", { class: e.real > 0 ? "unstable" : null },
        h("td.num", complexText(e)), h("td.num", fmt(e.damping, 3)), h("td.num", fmt(e.natural_frequency)),
        h("td.states", e.dominant_states.join(", ")))))));
}

function numbersTable(m, title) {
  return h("div.table-wrap.matrix-wrap", { tabindex: "0", role: "region", "aria-label": `All numbers of ${title}`, dataset: { testid: "matrix-numbers" } },
    h("table.data.matrix",
      h("thead", h("tr", h("th", { scope: "col" }, h("span.visually-hidden", "row")), (m.cols || []).map((c) => h("th.num", { scope: "col" }, c)))),
      h("tbody", (m.values || []).map((row, i) => h("tr", h("th", { scope: "row" }, (m.rows || [])[i] ?? i), row.map((v) => h("td.num", fmt(v))))))));
}

/**
 * One card for the run's state spaces (several systems -- a driver loop per preview time, a bicycle per
 * speed -- behind a "System" choice, so three 31-state systems are one card's height, not three: 3,700
 * px of a phone's page before) and one card per plain matrix. Returns {cards, plots: the heatmap divs
 * (to purge)}.
 */
export function matrixCards(run, matrices) {
  const plots = [];
  const groups = matrixGroups(matrices);
  const spaces = groups.filter((g) => !g.single);
  const cards = groups.filter((g) => g.single).map((g) => plainCard(run, g.single, plots));
  if (spaces.length) cards.unshift(stateSpaceCard(run, spaces, plots));
  return { cards, plots };
}

const q = (run, name) => `/runs/${run.id}/data?format=csv&matrix=${encodeURIComponent(name)}`;
const matHref = (run, system) => `/runs/${run.id}/data?format=mat${system ? `&system=${encodeURIComponent(system)}` : ""}`;

/** A heatmap with the numbers of the matrix shown under it; show(m) draws another matrix there. */
function matrixView() {
  const heat = h("div.heatmap", { dataset: { testid: "heatmap" } });
  const numbersHost = h("div");
  const show = (m) => {
    drawHeatmap(heat, m, `Heatmap of matrix ${m.name}: ${(m.rows || []).length} rows (${(m.rows || []).slice(0, 4).join(", ")}…) by ${(m.cols || []).length} columns`);
    append(clear(numbersHost), h("details.matrix-numbers", h("summary", `All numbers of ${m.name}`), numbersTable(m, m.name)));
  };
  return { heat, numbersHost, show };
}

function plainCard(run, one, plots) {
  const card = h("section.card.matrix-card", { dataset: { testid: `matrices-${slug(one.name)}` } }, h("h2", `Matrix ${one.name}`));
  const view = matrixView();
  append(card, view.heat, view.numbersHost,
    h("p.downloads-row", h("span.muted", "Download: "), dl(q(run, one.name), `${one.name}.csv`, `matrix-csv-${slug(one.name)}`)));
  plots.push(view.heat);
  card.draw = () => view.show(one); // drawn once the card is in the page (its width decides the layout)
  return card;
}

function stateSpaceCard(run, spaces, plots) {
  const several = spaces.length > 1;
  const title = several ? "State spaces" : spaces[0].system ? `State space: ${spaces[0].system}` : "State space";
  const card = h("section.card.matrix-card", { dataset: { testid: `matrices-${several ? "systems" : slug(spaces[0].system || "ss")}` } }, h("h2", title));
  const view = matrixView();
  const hint = h("p.hint");
  const eigenHost = h("div");
  const csvHost = h("span");
  let g = spaces[0];
  const letterSel = h("select", { id: uniqueId("mat"), dataset: { testid: "matrix-select" } });
  const fillLetters = () => {
    const keep = letterSel.value || "A";
    append(clear(letterSel), LETTERS.map((l) => h("option", { value: l, selected: l === keep },
      `${l}  (${(g.matrices[l].rows || []).length}×${(g.matrices[l].cols || []).length})`)));
  };
  const showSystem = () => {
    const A = g.matrices.A;
    hint.textContent = `${(A.rows || []).length} states, ${(g.matrices.B.cols || []).length} input(s), `
      + `${(g.matrices.C.rows || []).length} output(s). Colour: sign and size (log scale) of each entry; hover a cell for its value.`;
    fillLetters();
    view.show(g.matrices[letterSel.value]);
    const name = g.system ? `State space: ${g.system}` : "State space";
    append(clear(eigenHost), A.eigen && A.eigen.length ? [h("h3", "Eigenvalues of A"), eigenTable(A.eigen, name)] : null);
    append(clear(csvHost), LETTERS.map((l) => [dl(q(run, g.matrices[l].name), `${l}.csv`, `matrix-csv-${slug(g.matrices[l].name)}`), " "]));
  };
  letterSel.addEventListener("change", () => view.show(g.matrices[letterSel.value]));
  const pickers = [];
  if (several) {
    const sysSel = h("select", { id: uniqueId("sys"), dataset: { testid: "system-select" } },
      spaces.map((s, k) => h("option", { value: String(k) }, s.system || `system ${k + 1}`)));
    sysSel.addEventListener("change", () => { g = spaces[Number(sysSel.value)]; showSystem(); });
    pickers.push(h("div.field.inline", h("label", { for: sysSel.id }, "System"), sysSel));
  }
  pickers.push(h("div.field.inline", h("label", { for: letterSel.id }, "Matrix"), letterSel));
  // every system's dslin.mat stays one click away; the CSVs are the shown system's
  const mats = spaces.map((s) => [dl(matHref(run, s.system), `${dslinStem(s.system)}.mat`, `matrix-mat-${slug(s.system || "ss")}`), " "]);
  append(card, hint, h("div.matrix-pickers", pickers), view.heat, view.numbersHost, eigenHost,
    h("p.downloads-row", h("span.muted", "Download: "), csvHost, mats));
  plots.push(view.heat);
  card.draw = () => showSystem();
  return card;
}
