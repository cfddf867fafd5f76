// Replay of one episode: draws the aircraft at time t on the sector map.
// Data comes from the JSON in <script id="data">; see eval::replay for its fields.
"use strict";
const D = JSON.parse(document.getElementById("data").textContent);
const NS = "http://www.w3.org/2000/svg";
const COLOURS = ["#1f77b4", "#d62728", "#2ca02c", "#9467bd", "#ff7f0e", "#17becf", "#8c564b", "#e377c2"];
const GLYPH = ["\u25BC", "\u25CF", "\u25B2"]; // decelerate, hold, accelerate
const LOS_SHOW = 60; // seconds a loss of separation stays drawn
const OVERRIDE = "#f0a000"; // ring of an aircraft whose advisory a shield substituted
// The sector is drawn by Rust (scenarios::draw) into the page; this script
// draws the traffic into its empty "traffic" layer, placed through the same
// frame (D.map: margin, west, north, scale) so that both agree to the pixel.
const M = D.map;
const px = (x, y) => [M.margin + (x - M.west) * M.scale, M.margin + (M.north - y) * M.scale];

function el(name, attrs, parent) {
  const e = document.createElementNS(NS, name);
  for (const k in attrs) e.setAttribute(k, attrs[k]);
  if (parent) parent.appendChild(e);
  return e;
}

const layer = document.getElementById("traffic");

const end = D.steps.length ? D.steps[D.steps.length - 1].t + D.dt : 0;
const scrub = document.getElementById("scrub");
scrub.max = end;
let t = 0, playing = false, last = null;
const hash = /t=([0-9.]+)/.exec(location.hash);
if (hash) t = Math.min(parseFloat(hash[1]), end);

function render() {
  layer.replaceChildren();
  const k = Math.max(0, Math.min(Math.floor(t / D.dt), D.steps.length - 1));
  const step = D.steps[k];
  let airborne = 0;
  if (step) {
    for (const a of step.aircraft) {
      const [id, x0, y0, hdg, v, model, advisory, ended, overridden] = a;
      if (ended !== null && ended < t) continue;
      const dt = Math.max(0, Math.min(t, ended === null ? t : ended) - step.t);
      const [x, y] = px(x0 + Math.sin(hdg) * v * dt, y0 + Math.cos(hdg) * v * dt);
      const g = el("g", { class: "aircraft", "data-id": id }, layer);
      el("circle", { class: "protection", cx: x, cy: y, r: D.separation / 2 * M.scale, fill: "none", stroke: "#bbb", "stroke-width": 1, "stroke-dasharray": "4 4" }, g);
      if (overridden) {
        // The shield flew the fallback's advisory for this aircraft at this step.
        el("circle", { class: "override", cx: x, cy: y, r: 8, fill: "none", stroke: OVERRIDE, "stroke-width": 2 }, g);
      }
      el("circle", { cx: x, cy: y, r: 4.5, fill: COLOURS[model % COLOURS.length] }, g);
      const label = el("text", { x: x + 7, y: y + 4, "font-size": 11, fill: COLOURS[model % COLOURS.length] }, g);
      label.textContent = `${id} ${GLYPH[advisory]}${overridden ? "!" : ""}`;
      airborne++;
    }
  }
  for (const l of D.losses) {
    if (l.t <= t && t < l.t + LOS_SHOW) {
      for (const [x, y] of [px(l.xa, l.ya), px(l.xb, l.yb)]) {
        el("circle", { class: "protection los", cx: x, cy: y, r: D.separation / 2 * M.scale, fill: "rgba(255,0,0,0.12)", stroke: "red", "stroke-width": 2 }, layer);
      }
    }
  }
  const goals = D.goals.filter(g => g.t <= t).length;
  const losses = D.losses.filter(l => l.t <= t).length;
  const mm = Math.floor(t / 60), ss = Math.floor(t % 60);
  document.getElementById("time").textContent = `${mm}:${String(ss).padStart(2, "0")}`;
  document.getElementById("airborne").textContent = airborne;
  document.getElementById("goals").textContent = goals;
  document.getElementById("los").textContent = losses;
  scrub.value = t;
  document.body.dataset.time = t;
  document.body.dataset.airborne = airborne;
}

function frame(now) {
  if (playing) {
    if (last !== null) t = Math.min(end, t + (now - last) / 1000 * parseFloat(document.getElementById("speed").value));
    last = now;
    if (t >= end) playing = false;
    render();
    requestAnimationFrame(frame);
  } else {
    last = null;
  }
}

document.getElementById("play").onclick = () => { playing = !playing; if (playing) requestAnimationFrame(frame); };
document.getElementById("back").onclick = () => { playing = false; t = Math.max(0, t - D.dt); render(); };
document.getElementById("forward").onclick = () => { playing = false; t = Math.min(end, t + D.dt); render(); };
scrub.oninput = () => { t = parseFloat(scrub.value); render(); };
render();
