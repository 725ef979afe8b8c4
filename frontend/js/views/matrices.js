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

/** One card per system (or per plain matrix). Returns {cards, plots: the heatmap divs (to purge)}. */
export function matrixCards(run, matrices) {
  const plots = [];
  const cards = matrixGroups(matrices).map((g) => {
    const one = g.single;
    const title = one ? `Matrix ${one.name}` : g.system ? `State space: ${g.system}` : "State space";
    const id = one ? slug(one.name) : slug(g.system || "ss");
    const card = h("section.card.matrix-card", { dataset: { testid: `matrices-${id}` } }, h("h2", title));
    const A = one ? null : g.matrices.A;
    if (A) {
      append(card, h("p.hint", `${(A.rows || []).length} states, ${(g.matrices.B.cols || []).length} input(s), `
        + `${(g.matrices.C.rows || []).length} output(s). Colour: sign and size (log scale) of each entry; `
        + "hover a cell for its value."));
    }
    const heat = h("div.heatmap", { dataset: { testid: "heatmap" } });
    const numbersHost = h("div");
    const show = (m) => {
      drawHeatmap(heat, m, `Heatmap of matrix ${m.name}: ${(m.rows || []).length} rows (${(m.rows || []).slice(0, 4).join(", ")}…) by ${(m.cols || []).length} columns`);
      const det = h("details.matrix-numbers", h("summary", `All numbers of ${m.name}`), numbersTable(m, m.name));
      append(clear(numbersHost), det);
    };
    if (!one) {
      const selId = uniqueId("mat");
      const sel = h("select", { id: selId, dataset: { testid: "matrix-select" } },
        LETTERS.map((l) => h("option", { value: l }, `${l}  (${(g.matrices[l].rows || []).length}×${(g.matrices[l].cols || []).length})`)));
      sel.addEventListener("change", () => show(g.matrices[sel.value]));
      append(card, h("div.field.inline", h("label", { for: selId }, "Matrix"), sel));
    }
    append(card, heat, numbersHost);
    if (A && A.eigen && A.eigen.length) append(card, h("h3", "Eigenvalues of A"), eigenTable(A.eigen, title));
    const q = (name) => `/runs/${run.id}/data?format=csv&matrix=${encodeURIComponent(name)}`;
    const mat = one ? null : `/runs/${run.id}/data?format=mat${g.system ? `&system=${encodeURIComponent(g.system)}` : ""}`;
    append(card, h("p.downloads-row", h("span.muted", "Download: "),
      (one ? [one] : LETTERS.map((l) => g.matrices[l])).map((m) => [dl(q(m.name), `${m.name.split(":")[0]}.csv`, `matrix-csv-${slug(m.name)}`), " "]),
      mat ? dl(mat, `${dslinStem(g.system)}.mat`, `matrix-mat-${id}`) : null));
    plots.push(heat);
    // drawn once the card is in the page (its width decides the layout)
    card.draw = () => show(one || g.matrices.A);
    return card;
  });
  return { cards, plots };
}
