// Markdown with $...$ / $$...$$ equations: math is cut out before marked sees it (so "_" and "\\"
// survive), rendered with KaTeX, and the whole result sanitised with DOMPurify.
import { marked } from "../vendor/marked/marked.esm.js";
import DOMPurify from "../vendor/dompurify/purify.es.mjs";

marked.setOptions({ gfm: true, breaks: false });

function renderMath(tex, display) {
  const katex = window.katex;
  if (!katex) return display ? `<div class="math">${escapeHtml(tex)}</div>` : `<code>${escapeHtml(tex)}</code>`;
  try {
    return katex.renderToString(tex, { displayMode: display, throwOnError: false, output: "html" });
  } catch (err) {
    return `<code class="math-error">${escapeHtml(tex)}</code>`;
  }
}

export function escapeHtml(s) {
  return String(s).replace(/[&<>"']/g, (c) => ({ "&": "&amp;", "<": "&lt;", ">": "&gt;", '"': "&quot;", "'": "&#39;" })[c]);
}

/** Replace math by placeholders (skipping code spans/blocks), returning [text, rendered[]]. */
function extractMath(src) {
  const out = [];
  let text = "";
  let i = 0;
  const n = src.length;
  while (i < n) {
    // fenced code
    if ((i === 0 || src[i - 1] === "\n") && src.startsWith("```", i)) {
      const end = src.indexOf("\n```", i + 3);
      const stop = end < 0 ? n : src.indexOf("\n", end + 4) < 0 ? n : src.indexOf("\n", end + 4);
      text += src.slice(i, stop);
      i = stop;
      continue;
    }
    const c = src[i];
    if (c === "`") {
      const end = src.indexOf("`", i + 1);
      if (end > 0) { text += src.slice(i, end + 1); i = end + 1; continue; }
    }
    if (c === "\\" && src[i + 1] === "$") { text += "\\$"; i += 2; continue; }
    if (c === "$") {
      const display = src[i + 1] === "$";
      const open = display ? 2 : 1;
      const close = display ? src.indexOf("$$", i + 2) : findInlineClose(src, i + 1);
      if (close > i) {
        const tex = src.slice(i + open, close);
        out.push(renderMath(tex.trim(), display));
        const mark = `@@MATH${out.length - 1}@@`;
        if (display) {
          // A display equation is a block of its own, indented like the line it sits on: inside a
          // list item it stays in that item (at column 0 it would end the list).
          const lineStart = text.lastIndexOf("\n") + 1;
          const indent = (/^[ \t]*/.exec(text.slice(lineStart)) || [""])[0];
          const atLineStart = text.length - lineStart === indent.length;
          const prevBlank = lineStart === 0 || /\n[ \t]*\n$/.test(text.slice(0, lineStart)) || /^[ \t]*\n$/.test(text.slice(0, lineStart));
          const before = !atLineStart ? `\n\n${indent}` : prevBlank ? "" : `\n${indent}`;
          text += `${before}${mark}\n\n${indent}`;
        } else text += mark;
        i = close + open;
        continue;
      }
    }
    text += c;
    i += 1;
  }
  return [text, out];
}

function findInlineClose(src, from) {
  if (src[from] === " " || src[from] === undefined) return -1;
  for (let j = from; j < src.length; j++) {
    if (src[j] === "\n" && src[j + 1] === "\n") return -1;
    if (src[j] === "\\") { j++; continue; }
    if (src[j] === "$" && src[j - 1] !== " ") return j;
  }
  return -1;
}

/** Markdown (+ math) -> sanitised HTML string. */
export function markdownToHtml(src) {
  const [text, maths] = extractMath(String(src || ""));
  let html = marked.parse(text);
  html = html.replace(/(<p>)?@@MATH(\d+)@@(<\/p>)?/g, (m, p, k, q) => {
    const r = maths[Number(k)];
    if (p && q) return r.includes("katex-display") ? r : `<p>${r}</p>`;
    return (p || "") + r + (q || "");
  });
  return DOMPurify.sanitize(html, { ADD_ATTR: ["aria-hidden"], USE_PROFILES: { html: true, mathMl: true, svg: true } });
}

/** Render into an element (lab texts: trusted repo content, sanitised all the same). */
export function renderMarkdown(el, src) {
  el.innerHTML = markdownToHtml(src);
  el.classList.add("prose");
  return el;
}

/** Inline text with $math$ (task prompts, labels): no block markdown. */
export function renderInline(el, src) {
  const html = markdownToHtml(src).trim().replace(/^<p>([\s\S]*)<\/p>$/, "$1");
  el.innerHTML = html;
  return el;
}
