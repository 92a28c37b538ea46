// DOM nodes from data, never HTML from data: every string a client or the service hands us (point
// labels, asset names, device faults, error messages) becomes a text node. No innerHTML anywhere in
// the console; the Content-Security-Policy (no inline script) is the second line of defence.

// h("td", {class: "x", dataset: {ref: "a"}, title: "t"}, "text", childNode, [more], null)
export function h(tag, attrs = {}, ...children) {
  const el = document.createElement(tag);
  for (const [k, v] of Object.entries(attrs || {})) {
    if (v == null || v === false) continue;
    if (k.startsWith("on")) throw new Error(`h(): no inline handlers (${k}); use addEventListener`);
    if (k === "class") el.className = v;
    else if (k === "dataset") Object.assign(el.dataset, v);
    else if (k === "text") el.textContent = v;
    else el.setAttribute(k, v === true ? "" : String(v));
  }
  append(el, children);
  return el;
}

function append(el, children) {
  for (const c of children.flat(Infinity)) {
    if (c == null || c === false) continue;
    el.append(c instanceof Node ? c : document.createTextNode(String(c)));
  }
}

// replace an element's children with nodes/strings (strings as text)
export function fill(el, ...children) {
  el.replaceChildren();
  append(el, children);
  return el;
}

// the same for SVG elements (the live screen's plan view): svg("circle", {cx: 1, r: 4}), text as text nodes
const SVG_NS = "http://www.w3.org/2000/svg";
export function svg(tag, attrs = {}, ...children) {
  const el = document.createElementNS(SVG_NS, tag);
  for (const [k, v] of Object.entries(attrs || {})) {
    if (v == null || v === false) continue;
    if (k.startsWith("on")) throw new Error(`svg(): no inline handlers (${k}); use addEventListener`);
    if (k === "class") el.setAttribute("class", v);
    else if (k === "dataset") Object.assign(el.dataset, v);
    else el.setAttribute(k, String(v));
  }
  append(el, children);
  return el;
}
