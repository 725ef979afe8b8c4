// The model document being edited (schema "vdlab.rotational-model", see MODEL-DOC-CONTRACT.md) and
// its undo history. Pure state, no DOM: every change goes through commit(), which records one undo step
// and tells the listeners; the canvas and the forms redraw from the document.

export const SCHEMA = "vdlab.rotational-model";
const HISTORY = 200; // undo steps kept (snapshots of a document of at most a few dozen components)

export function emptyDocument(name = "My model") {
  return { schema: SCHEMA, version: 1, name, components: [], connections: [], outputs: [],
    experiment: { stop_time: 2.0, tolerance: 1e-6, interval: 0.001 } };
}

/** A document from the server (or null) made complete enough to edit: lists present, a layout for each component. */
export function normalise(doc) {
  const d = doc && typeof doc === "object" ? JSON.parse(JSON.stringify(doc)) : emptyDocument();
  d.schema = d.schema || SCHEMA;
  d.version = d.version || 1;
  d.components = Array.isArray(d.components) ? d.components : [];
  d.connections = Array.isArray(d.connections) ? d.connections : [];
  d.outputs = Array.isArray(d.outputs) ? d.outputs : [];
  d.experiment = { stop_time: 2.0, tolerance: 1e-6, interval: 0.001, ...(d.experiment || {}) };
  d.components.forEach((c, i) => {
    c.parameters = c.parameters && typeof c.parameters === "object" ? c.parameters : {};
    const l = c.layout || {};
    // a document written elsewhere (an import from Modelica) may have no layout: one row, left to right
    c.layout = { ...l, x: Number.isFinite(l.x) ? l.x : 40 + 150 * i, y: Number.isFinite(l.y) ? l.y : 120 };
  });
  return d;
}

/** "Inertia" -> "inertia1", the first name of that stem no component has. */
export function freshName(doc, type) {
  const stem = type.replace(/[^A-Za-z0-9]/g, "").replace(/^./, (c) => c.toLowerCase()) || "part";
  const taken = new Set(doc.components.map((c) => c.name));
  for (let k = 1; ; k++) if (!taken.has(`${stem}${k}`)) return `${stem}${k}`;
}

export const NAME_RX = /^[A-Za-z_][A-Za-z0-9_]{0,39}$/;

export function createEditorModel(initial, { onChange = () => {} } = {}) {
  let doc = normalise(initial);
  let undoStack = [];
  let redoStack = [];
  const listeners = [onChange];
  const snapshot = () => JSON.stringify(doc);
  let saved = snapshot();

  function emit(reason) { for (const fn of listeners) fn(doc, reason); }

  /** Apply fn(draft) as one undoable step; nothing recorded when fn changed nothing. */
  function commit(fn, reason = "edit") {
    const before = snapshot();
    const draft = JSON.parse(before);
    fn(draft);
    const after = JSON.stringify(draft);
    if (after === before) return false;
    undoStack.push(before);
    if (undoStack.length > HISTORY) undoStack.shift();
    redoStack = [];
    doc = draft;
    emit(reason);
    return true;
  }

  function undo() {
    if (!undoStack.length) return false;
    redoStack.push(snapshot());
    doc = JSON.parse(undoStack.pop());
    emit("undo");
    return true;
  }
  function redo() {
    if (!redoStack.length) return false;
    undoStack.push(snapshot());
    doc = JSON.parse(redoStack.pop());
    emit("redo");
    return true;
  }

  const find = (d, name) => d.components.find((c) => c.name === name);

  return {
    get doc() { return doc; },
    get canUndo() { return undoStack.length > 0; },
    get canRedo() { return redoStack.length > 0; },
    get dirty() { return snapshot() !== saved; },
    markSaved() { saved = snapshot(); emit("saved"); },
    listen(fn) { listeners.push(fn); },
    undo, redo, commit,
    /** Replace the whole document (load): clears the history. */
    load(next) { doc = normalise(next); undoStack = []; redoStack = []; saved = snapshot(); emit("load"); },
    component: (name) => find(doc, name),

    /** Add a component of palette entry `spec` at (x, y); its outputs are recorded. Returns its name. */
    add(spec, x, y) {
      const name = freshName(doc, spec.type);
      commit((d) => {
        d.components.push({ name, type: spec.type, parameters: {}, layout: { x: Math.round(x), y: Math.round(y) } });
        for (const o of spec.outputs || []) {
          const id = `${name}.${o.name}`;
          if (!d.outputs.includes(id)) d.outputs.push(id);
        }
      }, "add");
      return name;
    },
    remove(name) {
      commit((d) => {
        d.components = d.components.filter((c) => c.name !== name);
        d.connections = d.connections.filter(([a, b]) => a.split(".")[0] !== name && b.split(".")[0] !== name);
        d.outputs = d.outputs.filter((o) => o.split(".")[0] !== name);
      }, "remove");
    },
    move(name, x, y) {
      commit((d) => { const c = find(d, name); if (c) c.layout = { ...c.layout, x: Math.round(x), y: Math.round(y) }; }, "move");
    },
    /** Rename a component and every flange and output that names it; false when the name is taken or invalid. */
    rename(name, next) {
      if (next === name) return true;
      if (!NAME_RX.test(next) || find(doc, next)) return false;
      const swap = (ref) => (ref.split(".")[0] === name ? `${next}.${ref.split(".").slice(1).join(".")}` : ref);
      return commit((d) => {
        find(d, name).name = next;
        d.connections = d.connections.map(([a, b]) => [swap(a), swap(b)]);
        d.outputs = d.outputs.map(swap);
      }, "rename");
    },
    /** Set (value !== undefined) or clear (undefined: the palette's default applies) one parameter. */
    setParameter(name, param, value) {
      commit((d) => {
        const c = find(d, name);
        if (!c) return;
        if (value === undefined) delete c.parameters[param]; else c.parameters[param] = value;
      }, "parameter");
    },
    /** Connect two flanges "a.flange_b", "b.flange_a"; false when it is the same flange or already connected. */
    connect(a, b) {
      if (a === b) return false;
      const same = ([p, q]) => (p === a && q === b) || (p === b && q === a);
      if (doc.connections.some(same)) return false;
      return commit((d) => { d.connections.push([a, b]); }, "connect");
    },
    disconnect(index) {
      commit((d) => { d.connections.splice(index, 1); }, "disconnect");
    },
    setOutput(id, on) {
      commit((d) => {
        d.outputs = d.outputs.filter((o) => o !== id);
        if (on) d.outputs.push(id);
      }, "outputs");
    },
    setExperiment(key, value) { commit((d) => { d.experiment[key] = value; }, "experiment"); },
    setName(text) { commit((d) => { d.name = text; }, "name"); },
  };
}

/**
 * Where a server error points: {component: index} or {connection: index}, from a field path such as
 * "document.components.2.parameters.J", "inputs.model.connections.1" or a loc list.
 */
export function errorTarget(field) {
  const parts = Array.isArray(field) ? field.map(String) : String(field || "").split(".");
  for (let i = 0; i < parts.length - 1; i++) {
    const n = Number(parts[i + 1]);
    if (!Number.isInteger(n)) continue;
    if (parts[i] === "components") return { component: n, parameter: parts[i + 2] === "parameters" ? parts[i + 3] : null, rest: parts.slice(i + 2).join(".") };
    if (parts[i] === "connections") return { connection: n };
    if (parts[i] === "outputs") return { output: n };
  }
  if (parts.includes("experiment")) return { experiment: parts[parts.indexOf("experiment") + 1] || null };
  return {};
}
