"""Modelica source out (and back in) for model documents: ``Modelica.Mechanics.Rotational`` (MSL 4.0).

:func:`to_modelica` writes one ``model`` with a component per document component (the MSL class and
parameter names of :data:`models.rotational.catalog.TYPES`), a ``Modelica.Blocks.Sources`` block per
signal (connected to the clutch's ``f_normalized`` or the torque's ``tau``), a ``connect`` per
connection, the layout as ``Placement`` annotations and the experiment annotation. Every ``"$name"``
value becomes a top-level ``parameter Real`` holding the value it had (the student's), whose description
string is ``"$name"``, so the model opens in OMEdit or Dymola and comes back as the same document.

:func:`from_modelica` reads that subset back (a small strict parser: anything outside the subset is an
error naming the line), so document -> .mo -> document is the identity on :func:`explicit` documents.
Outputs, which Modelica has no place for, travel in a vendor annotation ``__vdlab(outputs = {...})``.
"""

from __future__ import annotations

import re
from typing import Any, Mapping

from models.rotational.catalog import SCHEMA_NAME, SIGNALS, TYPES, VERSION
from models.rotational.document import DocumentInvalid, ValidationError

MSL_SIGNAL_PARAMS = {"value": "k", "start_time": "startTime"}  # document field -> MSL block parameter
SIGNAL_INPUT = {"Clutch": ("normal_force", "f_normalized"), "Brake": ("normal_force", "f_normalized"),
                "Torque": ("tau", "tau")}  # component type -> (document parameter, MSL input connector)
MAX_SOURCE = 200_000  # characters of Modelica source read


# --------------------------------------------------------------------------------------------
# the explicit document: every parameter written out (what export and import agree on)
# --------------------------------------------------------------------------------------------


def _explicit_signal(value: Any) -> dict[str, Any]:
    if not isinstance(value, Mapping):
        return {"signal": "constant", "value": value}
    kind = SIGNALS[value["signal"]]
    return {"signal": kind.kind, **{f.name: value.get(f.name, f.default) for f in kind.fields}}


def explicit(document: Mapping[str, Any]) -> dict[str, Any]:
    """The document with every default written out: all parameters, signals as objects, a one-row mu
    table as its number, the outputs listed, the whole experiment. Same physics, one spelling."""
    comps = []
    for c in document["components"]:
        t = TYPES[c["type"]]
        given = c.get("parameters", {})
        params: dict[str, Any] = {}
        for p in t.parameters:
            v = given.get(p.name, p.default)
            if p.kind == "signal":
                v = _explicit_signal(v)
            elif p.kind == "table" and isinstance(v, list) and len(v) == 1:
                v = v[0][1]
            params[p.name] = v
        out = {"name": c["name"], "type": c["type"], "parameters": params}
        if c.get("layout"):
            out["layout"] = dict(c["layout"])
        comps.append(out)
    outputs = document.get("outputs")
    if outputs is None:
        outputs = [f"{c['name']}.w" for c in comps if c["type"] == "Inertia"] + \
                  [f"{c['name']}.tau" for c in comps if c["type"] not in ("Inertia", "Fixed", "SpeedSensor")]
    e = document.get("experiment", {})
    return {"schema": SCHEMA_NAME, "version": VERSION, "name": document.get("name", "model"), "components": comps,
            "connections": [list(p) for p in document.get("connections", [])], "outputs": list(outputs),
            "experiment": {"stop_time": e.get("stop_time", 2.0), "tolerance": e.get("tolerance", 1e-6),
                           "interval": e.get("interval", 1e-3)}}


# --------------------------------------------------------------------------------------------
# export
# --------------------------------------------------------------------------------------------


def _num(v: float) -> str:
    return repr(float(v))


def model_identifier(name: str) -> str:
    words = re.findall(r"[A-Za-z0-9]+", name) or ["Model"]
    ident = "".join(w[:1].upper() + w[1:] for w in words)
    return ident if ident[0].isalpha() else "M" + ident


def to_modelica(document: Mapping[str, Any], parameters: Mapping[str, float] | None = None) -> str:
    """The document (already valid) as Modelica source; ``parameters`` give the ``"$name"`` values."""
    doc = explicit(document)
    parameters = dict(parameters or {})
    taken = {c["name"] for c in doc["components"]}
    refs: dict[str, str] = {}  # "$name" -> Modelica parameter name

    def value(v: Any) -> str:
        if isinstance(v, bool):
            return "true" if v else "false"
        if isinstance(v, str):  # "$name"
            name = v[1:]
            if v not in refs:
                mname = name if name not in taken else f"{name}_par"
                taken.add(mname)
                refs[v] = mname
            return refs[v]
        if isinstance(v, list):  # a table: [a, b; c, d]
            return "[" + "; ".join(", ".join(value(x) for x in row) for row in v) + "]"
        return _num(v)

    lines, blocks, connects = [], [], []
    kinds = {c["name"]: TYPES[c["type"]] for c in doc["components"]}

    def msl_flange(ref: str) -> str:  # "diff.carrier" -> "diff.ring" (the MSL class's own flange names)
        comp, flange = ref.split(".")
        return f"{comp}.{(kinds[comp].msl_flanges or {}).get(flange, flange)}"

    for c in doc["components"]:
        t = TYPES[c["type"]]
        mods = [t.msl_fixed] if t.msl_fixed else []
        for p in t.parameters:
            v = c["parameters"][p.name]
            if p.kind == "signal":
                block = f"{c['name']}_{p.name}"
                while block in taken:
                    block += "_signal"
                taken.add(block)
                kind = SIGNALS[v["signal"]]
                bmods = ", ".join(f"{MSL_SIGNAL_PARAMS.get(f.name, f.name)} = {value(v[f.name])}" for f in kind.fields)
                blocks.append(f"  {kind.msl} {block}({bmods});")
                connects.append(f"  connect({block}.y, {c['name']}.{SIGNAL_INPUT[c['type']][1]});")
            elif p.kind == "table":
                mods.append(f"mu_pos = {value(v if isinstance(v, list) else [[0.0, v]])}")
            elif c["type"] == "Inertia" and p.name in ("phi", "w"):
                # a massless flange (J = 0) takes its start from what it is tied to: not fixed, or the
                # initial equations of a tool would be over-determined
                fixed = ", fixed = true" if c["parameters"]["J"] != 0 else ""
                mods.append(f"{p.name}(start = {value(v)}{fixed})")
            else:
                mods.append(f"{p.name} = {value(v)}")
        lines.append(f"  {t.msl} {c['name']}" + (f"({', '.join(mods)})" if mods else "") + _placement(c) + ";")
    for a, b in doc["connections"]:
        connects.append(f"  connect({msl_flange(a)}, {msl_flange(b)});")
    e = doc["experiment"]
    outputs = ", ".join(f'"{o}"' for o in doc["outputs"])
    params = [f"  parameter Real {refs[r]} = {_num(parameters[r[1:]]) if r[1:] in parameters else '0.0'} \"{r}\";"
              for r in refs]
    ident = model_identifier(doc["name"])
    text = [f'model {ident} "{_escape(doc["name"])}"', *params, *lines, *blocks, "equation", *connects,
            f"  annotation(experiment(StartTime = 0.0, StopTime = {_num(e['stop_time'])}, Tolerance = "
            f"{_num(e['tolerance'])}, Interval = {_num(e['interval'])}), __vdlab(outputs = {{{outputs}}}));",
            f"end {ident};", ""]
    return "\n".join(text)


def _escape(s: str) -> str:
    return s.replace("\\", "\\\\").replace('"', '\\"')


def _placement(c: Mapping[str, Any]) -> str:
    lay = c.get("layout")
    if not lay or "x" not in lay or "y" not in lay:
        return ""
    rot = f", rotation = {_num(lay['rotation'])}" if "rotation" in lay else ""
    # the editor's y grows downwards, Modelica's upwards
    return (f" annotation(Placement(transformation(origin = {{{_num(lay['x'])}, {_num(-float(lay['y']))}}}, "
            f"extent = {{{{-10.0, -10.0}}, {{10.0, 10.0}}}}{rot})))")


# --------------------------------------------------------------------------------------------
# import: the subset to_modelica writes
# --------------------------------------------------------------------------------------------

_TOKEN = re.compile(r'\s+|//[^\n]*|/\*.*?\*/|(?P<str>"(?:[^"\\]|\\.)*")|(?P<num>\d+(?:\.\d*)?(?:[eE][+-]?\d+)?|\.\d+(?:[eE][+-]?\d+)?)'
                    r'|(?P<id>[A-Za-z_][A-Za-z0-9_]*(?:\.[A-Za-z_][A-Za-z0-9_]*)*)|(?P<p>[(){}\[\],;=\-])', re.S)


class _Tokens:
    def __init__(self, text: str):
        self.items: list[tuple[str, str, int]] = []
        pos, line = 0, 1
        while pos < len(text):
            m = _TOKEN.match(text, pos)
            if m is None:
                raise _err(line, f"unexpected character {text[pos]!r}")
            kind = m.lastgroup
            if kind:
                self.items.append((kind, m.group(kind), line))
            line += m.group(0).count("\n")
            pos = m.end()
        self.i = 0

    def peek(self, k: int = 0) -> tuple[str, str, int]:
        return self.items[self.i + k] if self.i + k < len(self.items) else ("eof", "", self.items[-1][2] if self.items else 1)

    def take(self, want: str | None = None) -> tuple[str, str, int]:
        tok = self.peek()
        if want is not None and tok[1] != want:
            raise _err(tok[2], f"expected {want!r}, found {tok[1] or 'the end'!r}")
        self.i += 1
        return tok


def _err(line: int, message: str) -> DocumentInvalid:
    return DocumentInvalid([ValidationError((f"line {line}",), message)])


def _value(ts: _Tokens) -> Any:
    kind, text, line = ts.peek()
    if text == "-":
        ts.take()
        v = _value(ts)
        if not isinstance(v, float):
            raise _err(line, "a minus sign must precede a number")
        return -v
    if kind == "num":
        ts.take()
        return float(text)
    if kind == "str":
        ts.take()
        return bytes(text[1:-1], "utf-8").decode("unicode_escape")
    if kind == "id":
        ts.take()
        if text in ("true", "false"):
            return text == "true"
        if ts.peek()[1] == "(":
            return ("call", text, _modifications(ts))
        return ("ref", text)
    if text == "{":
        ts.take()
        items = []
        while ts.peek()[1] != "}":
            items.append(_value(ts))
            if ts.peek()[1] == ",":
                ts.take()
        ts.take("}")
        return items
    if text == "[":
        ts.take()
        rows, row = [], []
        while True:
            row.append(_value(ts))
            sep = ts.take()[1]
            if sep == ";":
                rows.append(row)
                row = []
            elif sep == "]":
                rows.append(row)
                return ("matrix", rows)
            elif sep != ",":
                raise _err(line, "a matrix is [a, b; c, d]")
    raise _err(line, f"unexpected {text or 'end of text'!r}")


def _modifications(ts: _Tokens) -> dict[str, Any]:
    ts.take("(")
    out: dict[str, Any] = {}
    while ts.peek()[1] != ")":
        kind, name, line = ts.take()
        if kind != "id":
            raise _err(line, f"expected a name, found {name!r}")
        if ts.peek()[1] == "(":
            out[name] = _modifications(ts)
            if ts.peek()[1] == "=":
                ts.take()
                out[name] = {**out[name], "=": _value(ts)}
        else:
            ts.take("=")
            out[name] = _value(ts)
        if ts.peek()[1] == ",":
            ts.take()
    ts.take(")")
    return out


def _doc_flange(ref: str, comps: list[dict[str, Any]]) -> str:
    """"diff.ring" -> "diff.carrier": the document's flange name of an MSL class's own."""
    comp, _, flange = ref.partition(".")
    t = next((TYPES[c["type"]] for c in comps if c["name"] == comp), None)
    back = {v: k for k, v in ((t.msl_flanges if t else None) or {}).items()}
    return f"{comp}.{back.get(flange, flange)}"


def from_modelica(source: str) -> dict[str, Any]:
    """The document of a model written by :func:`to_modelica` (DocumentInvalid names the line otherwise)."""
    if not isinstance(source, str) or len(source) > MAX_SOURCE:
        raise _err(1, f"the source must be text of at most {MAX_SOURCE} characters")
    ts = _Tokens(source)
    ts.take("model")
    ident = ts.take()[1]
    name = _value(ts) if ts.peek()[0] == "str" else ident
    by_msl = {t.msl: t for t in TYPES.values()}
    sig_by_msl = {s.msl: s for s in SIGNALS.values()}
    refs: dict[str, str] = {}
    comps: list[dict[str, Any]] = []
    signals: dict[str, dict[str, Any]] = {}
    while ts.peek()[1] != "equation":
        kind, word, line = ts.take()
        if word == "parameter":
            ts.take("Real")
            pname = ts.take()[1]
            ts.take("=")
            _value(ts)
            desc = _value(ts) if ts.peek()[0] == "str" else ""
            if not (isinstance(desc, str) and desc.startswith("$")):
                raise _err(line, f"parameter {pname}: its description must be the document's \"$name\"")
            refs[pname] = desc
            ts.take(";")
            continue
        cname = ts.take()[1]
        mods = _modifications(ts) if ts.peek()[1] == "(" else {}
        ann = None
        if ts.peek()[1] == "annotation":
            ts.take()
            ann = _modifications(ts)
        ts.take(";")
        if word in sig_by_msl:
            s = sig_by_msl[word]
            inv = {v: k for k, v in MSL_SIGNAL_PARAMS.items()}
            signals[cname] = {"signal": s.kind, **{inv.get(k, k): v for k, v in mods.items()}}
        elif word in by_msl:
            fixed = by_msl[word].msl_fixed
            if fixed and mods.get(fixed.split(" = ")[0]) != float(fixed.split(" = ")[1]):
                raise _err(line, f"{word} is read only as {by_msl[word].title} ({fixed})")
            comps.append({"name": cname, "type": by_msl[word].type, "mods": mods, "ann": ann, "line": line})
        else:
            raise _err(line, f"{word} is not a class this importer reads (Modelica.Mechanics.Rotational subset)")
    ts.take("equation")
    connections, feeds = [], {}
    annotation: dict[str, Any] = {}
    while ts.peek()[1] != "end":
        kind, word, line = ts.take()
        if word == "connect":
            ts.take("(")
            a = ts.take()[1]
            ts.take(",")
            b = ts.take()[1]
            ts.take(")")
            if ts.peek()[1] == "annotation":
                ts.take()
                _modifications(ts)
            ts.take(";")
            if a.split(".")[0] in signals:
                feeds[b] = a.split(".")[0]
            else:
                connections.append([_doc_flange(a, comps), _doc_flange(b, comps)])
        elif word == "annotation":
            annotation = _modifications(ts)
            ts.take(";")
        else:
            raise _err(line, f"unexpected {word!r} in the equations (only connect and annotation)")
    ts.take("end")

    def doc_value(v: Any) -> Any:
        if isinstance(v, tuple) and v[0] == "ref":
            if v[1] not in refs:
                raise _err(0, f"{v[1]} is not a declared parameter")
            return refs[v[1]]
        if isinstance(v, tuple) and v[0] == "matrix":
            return [[doc_value(x) for x in row] for row in v[1]]
        return v

    out_comps = []
    for c in comps:
        t = TYPES[c["type"]]
        params: dict[str, Any] = {}
        for p in t.parameters:
            if p.kind == "signal":
                block = feeds.get(f"{c['name']}.{SIGNAL_INPUT[c['type']][1]}")
                if block is None:
                    raise _err(c["line"], f"{c['name']}.{SIGNAL_INPUT[c['type']][1]} is not connected to a source block")
                params[p.name] = {k: doc_value(v) for k, v in signals[block].items()}
                continue
            raw = c["mods"].get(p.name, p.default)
            if isinstance(raw, dict):  # phi(start = ..., fixed = true)
                raw = raw.get("start", p.default)
            v = doc_value(raw)
            if p.kind == "table" and isinstance(v, list) and len(v) == 1:
                v = v[0][1]
            params[p.name] = v
        entry = {"name": c["name"], "type": c["type"], "parameters": params}
        place = ((c["ann"] or {}).get("Placement") or {}).get("transformation")
        if place and "origin" in place:
            x, y = place["origin"]
            entry["layout"] = {"x": x, "y": -y, **({"rotation": place["rotation"]} if "rotation" in place else {})}
        out_comps.append(entry)
    exp = annotation.get("experiment", {})
    outputs = (annotation.get("__vdlab") or {}).get("outputs", [])
    return {"schema": SCHEMA_NAME, "version": VERSION, "name": name, "components": out_comps,
            "connections": connections, "outputs": list(outputs),
            "experiment": {"stop_time": exp.get("StopTime", 2.0), "tolerance": exp.get("Tolerance", 1e-6),
                           "interval": exp.get("Interval", 1e-3)}}
