// ridgelink replay page: draws the embedded run (JSON in #run-data).
// API on window.replay: seek(t_s), time(), play(), pause(), toPixel(x_m, y_m),
// robotColor(i), ready, data.
(function () {
  "use strict";
  var D = JSON.parse(document.getElementById("run-data").textContent);
  var N = D.ids.length, T = D.t_ms.length;
  var END = D.end_ms / 1000;
  var $ = function (id) { return document.getElementById(id); };
  var SVGNS = $("timeline").namespaceURI;

  // ---------------------------------------------------------------- helpers
  function rgb(c, a) {
    return a === undefined ? "rgb(" + c[0] + "," + c[1] + "," + c[2] + ")"
      : "rgba(" + c[0] + "," + c[1] + "," + c[2] + "," + a + ")";
  }
  function fmt(t) { return t.toFixed(1); }
  function label(k) { return "R" + D.ids[k]; }
  // index of the last element of sorted a that is <= v (-1: none)
  function lastLE(a, v) {
    var lo = 0, hi = a.length - 1, r = -1;
    while (lo <= hi) {
      var m = (lo + hi) >> 1;
      if (a[m] <= v) { r = m; lo = m + 1; } else hi = m - 1;
    }
    return r;
  }
  function el(tag, attrs, parent) {
    var e = document.createElementNS(SVGNS, tag);
    for (var k in attrs) e.setAttribute(k, attrs[k]);
    if (parent) parent.appendChild(e);
    return e;
  }
  function textEl(tag, text, cls) {
    var e = document.createElement(tag);
    if (cls) e.className = cls;
    e.textContent = text;
    return e;
  }

  // ------------------------------------------------------------- the header
  $("title").textContent = D.title;
  $("summary-line").textContent = D.summary;
  var v = $("verdict");
  v.textContent = D.verdict || "";
  if (D.passed !== null) v.className = D.passed ? "ok" : "bad";
  var note = "tick " + (D.tick_ms / 1000) + " s, " + D.ticks_total + " ticks, " + N +
    " robots, " + D.targets.length + " targets, end " + fmt(END) + " s";
  $("note").textContent = note;
  if (D.stride > 1) {
    var w = textEl("span", " — a large run: this page keeps one tick in " + D.stride +
      " (" + D.ticks_kept + " of " + D.ticks_total + ")", "warn");
    $("note").appendChild(w);
  }

  // -------------------------------------------------------------- the field
  var canvas = $("field"), ctx = canvas.getContext("2d");
  var B = D.bounds_mm, PAD = 14, MAXW = 660, MAXH = 600;
  var wM = (B[2] - B[0]) / 1000, hM = (B[3] - B[1]) / 1000;
  var scale = Math.min((MAXW - 2 * PAD) / Math.max(wM, 1e-3), (MAXH - 2 * PAD) / Math.max(hM, 1e-3));
  var CW = Math.ceil(wM * scale + 2 * PAD), CH = Math.ceil(hM * scale + 2 * PAD);
  var dpr = window.devicePixelRatio || 1;
  canvas.style.width = CW + "px";
  canvas.style.height = CH + "px";
  $("field-box").style.width = (CW + 18) + "px";        // its padding and border
  canvas.width = Math.round(CW * dpr);
  canvas.height = Math.round(CH * dpr);
  function X(xmm) { return PAD + (xmm - B[0]) / 1000 * scale; }
  function Y(ymm) { return PAD + (B[3] - ymm) / 1000 * scale; }
  var R = D.radius_mm / 1000 * scale;           // disc radius in CSS px
  var RD = Math.max(R, 4);                      // ... at least 4 px to be seen

  function polyline(c, pts) {
    c.beginPath();
    for (var i = 0; i < pts.length; i++) {
      if (i) c.lineTo(X(pts[i][0]), Y(pts[i][1])); else c.moveTo(X(pts[i][0]), Y(pts[i][1]));
    }
  }

  // what does not change: drawn once into an offscreen canvas
  var bg = document.createElement("canvas");
  bg.width = canvas.width; bg.height = canvas.height;
  (function () {
    var c = bg.getContext("2d");
    c.setTransform(dpr, 0, 0, dpr, 0, 0);
    c.fillStyle = "#fcfbf7"; c.fillRect(0, 0, CW, CH);
    polyline(c, D.field.outline);
    c.closePath();
    c.fillStyle = "#f2ead8"; c.fill();
    c.lineWidth = 1.5; c.strokeStyle = "#8a7a5c"; c.stroke();
    c.lineWidth = 1.2; c.strokeStyle = "#c2b392";
    D.field.rows.forEach(function (r) { polyline(c, r); c.stroke(); });
    c.setLineDash([5, 3]); c.lineWidth = 1.5; c.strokeStyle = "#4a9a3a";
    D.field.crops.forEach(function (r) { polyline(c, r); c.stroke(); });
    c.setLineDash([]);
    // garage squares around the discs, not over each other
    var gap = Infinity;
    D.garages.forEach(function (p, a) {
      D.garages.forEach(function (q, b) {
        if (a < b) gap = Math.min(gap, Math.hypot(X(p[0]) - X(q[0]), Y(p[1]) - Y(q[1])));
      });
    });
    var g = Math.min(RD + 3, Math.max(RD, 0.45 * gap));
    D.garages.forEach(function (p) {
      c.fillStyle = "#fff"; c.strokeStyle = "#444"; c.lineWidth = 1.2;
      c.fillRect(X(p[0]) - g, Y(p[1]) - g, 2 * g, 2 * g);
      c.strokeRect(X(p[0]) - g, Y(p[1]) - g, 2 * g, 2 * g);
    });
    // scale bar
    var nice = [0.5, 1, 2, 5, 10, 20, 50, 100], m = nice[0];
    for (var i = 0; i < nice.length; i++) if (nice[i] * scale <= 90) m = nice[i];
    var x0 = 10, y0 = CH - 8, len = m * scale;
    c.strokeStyle = "#333"; c.lineWidth = 2;
    c.beginPath(); c.moveTo(x0, y0 - 4); c.lineTo(x0, y0); c.lineTo(x0 + len, y0); c.lineTo(x0 + len, y0 - 4);
    c.stroke();
    c.fillStyle = "#333"; c.font = "11px system-ui, sans-serif"; c.textBaseline = "bottom";
    c.fillText(m + " m", x0 + len + 5, y0 + 2);
  })();

  var TC = D.target_colors;
  var TR = Math.max(2.5, Math.min(0.12 * scale, 0.6 * RD));
  var marks = D.events.filter(function (e) {
    return (e.k === "collision" || e.k === "crop_damage") && e.x !== undefined;
  });

  var cur = 0;                 // the time shown, s
  var idx = 0;                 // its tick (index into D.t_ms)

  function draw() {
    var c = ctx, tms = cur * 1000 + 1e-6, k, j;
    c.setTransform(1, 0, 0, 1, 0, 0);
    c.drawImage(bg, 0, 0);
    c.setTransform(dpr, 0, 0, dpr, 0, 0);
    // targets
    for (k = 0; k < D.targets.length; k++) {
      var tg = D.targets[k], done = tg[3] >= 0 && tg[3] <= tms;
      c.beginPath(); c.arc(X(tg[0]), Y(tg[1]), TR, 0, 2 * Math.PI);
      c.fillStyle = rgb(done ? TC.sprayed : TC.unsprayed); c.fill();
      c.lineWidth = 1; c.strokeStyle = done ? "#1b5e20" : "#7a1010"; c.stroke();
    }
    // trails
    c.lineWidth = scale >= 15 ? 2 : 1.25; c.lineJoin = "round"; c.lineCap = "round";
    for (j = 0; j < N; j++) {
      var xs = D.x[j], ys = D.y[j], lx = X(xs[0]), ly = Y(ys[0]);
      c.beginPath(); c.moveTo(lx, ly);
      for (k = 1; k <= idx; k++) {
        var px = X(xs[k]), py = Y(ys[k]);
        if (k === idx || Math.abs(px - lx) + Math.abs(py - ly) > 0.75) { c.lineTo(px, py); lx = px; ly = py; }
      }
      c.strokeStyle = rgb(D.colors[j], 0.55); c.stroke();
    }
    // collisions and crop damage that happened
    for (k = 0; k < marks.length; k++) {
      var e = marks[k];
      if (e.t > tms) break;
      var ex = X(e.x), ey = Y(e.y);
      if (e.k === "collision") {
        c.strokeStyle = "#d62728"; c.lineWidth = 2.5; c.beginPath();
        c.moveTo(ex - 6, ey - 6); c.lineTo(ex + 6, ey + 6); c.moveTo(ex + 6, ey - 6); c.lineTo(ex - 6, ey + 6);
        c.stroke();
      } else {
        c.fillStyle = "#a50f15"; c.beginPath();
        c.moveTo(ex, ey - 6); c.lineTo(ex + 5.5, ey + 4); c.lineTo(ex - 5.5, ey + 4); c.closePath(); c.fill();
      }
    }
    // labels, then the discs on top of everything
    c.font = "600 11px system-ui, sans-serif"; c.textBaseline = "alphabetic";
    c.lineWidth = 3; c.strokeStyle = "rgba(255,255,255,0.9)"; c.lineJoin = "round";
    for (j = 0; j < N; j++) {
      var txt = label(j) + (decisions[j] ? " · " + decisions[j].d : "");
      var lxp = X(D.x[j][idx]) + RD + 2, lyp = Y(D.y[j][idx]) - RD + 1;
      var tw = c.measureText(txt).width;
      if (lxp + tw > CW - 2) lxp = X(D.x[j][idx]) - RD - 2 - tw;     // keep it on the canvas
      if (lyp < 12) lyp = Y(D.y[j][idx]) + RD + 11;
      c.strokeText(txt, lxp, lyp);
      c.fillStyle = "#222"; c.fillText(txt, lxp, lyp);
    }
    for (j = 0; j < N; j++) {
      var cx = X(D.x[j][idx]), cy = Y(D.y[j][idx]), h = D.h[j][idx] * Math.PI / 180;
      c.beginPath(); c.arc(cx, cy, RD, 0, 2 * Math.PI);
      c.fillStyle = rgb(D.colors[j]); c.fill();
      c.lineWidth = 1; c.strokeStyle = "#1a1a1a"; c.stroke();
      // heading: a white wedge at the rim, the centre stays the robot's colour
      var ux = Math.cos(h), uy = -Math.sin(h);
      c.beginPath();
      c.moveTo(cx + ux * RD * 0.92, cy + uy * RD * 0.92);
      c.lineTo(cx + ux * RD * 0.45 - uy * RD * 0.34, cy + uy * RD * 0.45 + ux * RD * 0.34);
      c.lineTo(cx + ux * RD * 0.45 + uy * RD * 0.34, cy + uy * RD * 0.45 - ux * RD * 0.34);
      c.closePath(); c.fillStyle = "#fff"; c.fill();
    }
  }

  // ------------------------------------------------ per-robot derived data
  var sprays = [], avoids = [];
  for (var j0 = 0; j0 < N; j0++) { sprays.push([]); avoids.push([]); }
  D.events.forEach(function (e, i) {
    e.i = i;
    e.lanes.forEach(function (l) {
      if (e.k === "spray") sprays[l].push(e.t);
      if (e.k === "avoid") avoids[l].push(e);
    });
  });
  var avoidT = avoids.map(function (a) { return a.map(function (e) { return e.t; }); });
  var decisions = [];           // per robot: the avoid event in force, or null
  function updateDecisions(tms) {
    decisions = [];
    for (var j = 0; j < N; j++) {
      var k = lastLE(avoidT[j], tms), e = k >= 0 ? avoids[j][k] : null;
      decisions.push(e && (e.end === undefined || tms < e.end) ? e : null);
    }
  }

  // -------------------------------------------------------- the robot panel
  var rows = [];
  var tbody = document.querySelector("#robots tbody");
  for (var j1 = 0; j1 < N; j1++) {
    var tr = document.createElement("tr");
    var td0 = document.createElement("td");
    var dot = textEl("span", "", "dot"); dot.style.background = rgb(D.colors[j1]);
    td0.appendChild(dot); td0.appendChild(document.createTextNode(label(j1)));
    var cells = { state: textEl("span", "", "state"), sprayed: textEl("td", "", "num"),
      decision: document.createElement("td"), pos: textEl("td", "", "num") };
    var td1 = document.createElement("td"); td1.appendChild(cells.state);
    tr.appendChild(td0); tr.appendChild(td1); tr.appendChild(cells.sprayed);
    tr.appendChild(cells.decision); tr.appendChild(cells.pos);
    tbody.appendChild(tr);
    rows.push(cells);
  }
  function set(elm, text) { if (elm.textContent !== text) elm.textContent = text; }
  function updatePanel(tms) {
    set($("panel-time"), "at " + fmt(cur) + " s");
    for (var j = 0; j < N; j++) {
      var r = rows[j], s = D.s[j][idx], name = D.states[s] || ("state " + s);
      set(r.state, name);
      r.state.style.background = D.state_colors[s] || "#888";
      r.state.style.color = (name === "in_row" || name === "no_fix" || name === "detour" ||
        name === "spraying" || name === "homing") ? "#fff" : "#222";
      set(r.sprayed, (lastLE(sprays[j], tms) + 1) + "/" + D.own_targets[j]);
      var d = decisions[j];
      set(r.decision, d ? d.name : "—");
      r.decision.className = d ? "decision" : "none";
      r.decision.title = d ? d.text : "";
      set(r.pos, "(" + (D.x[j][idx] / 1000).toFixed(2) + ", " + (D.y[j][idx] / 1000).toFixed(2) + ")");
    }
  }

  // ---------------------------------------------------- recent events list
  var eventT = D.events.map(function (e) { return e.t; });
  var shownCount = -1;
  function updateRecent(tms) {
    var n = lastLE(eventT, tms) + 1;
    set($("event-count"), n + " of " + D.events.length);
    if (n === shownCount) return;
    shownCount = n;
    var ol = $("recent");
    ol.textContent = "";
    for (var k = n - 1; k >= Math.max(0, n - 40); k--) {
      var e = D.events[k], li = document.createElement("li"), b = document.createElement("button");
      b.type = "button"; b.className = "k-" + e.k; b.title = e.text;
      b.dataset.t = e.t / 1000;
      b.appendChild(textEl("span", fmt(e.t / 1000) + " s", "t"));
      b.appendChild(document.createTextNode(e.text));
      li.appendChild(b); ol.appendChild(li);
    }
  }
  $("recent").addEventListener("click", function (ev) {
    var b = ev.target.closest("button");
    if (b) { pause(); seek(parseFloat(b.dataset.t)); }
  });

  // ------------------------------------------------------------ the timeline
  var svg = $("timeline");
  var LABEL_W = 58, RIGHT = 14, TL_W = 1100 - 2 * 13;       // inside #player's padding + border
  var TRACK = TL_W - LABEL_W - RIGHT;
  var LANE_H = N <= 8 ? 30 : (N <= 16 ? 22 : 16);
  var globalEvents = D.events.filter(function (e) { return e.lanes.length === 0 && e.k !== "home"; });
  var hasGlobal = globalEvents.length > 0;
  var lanesTop = 4, laneY = function (j) { return lanesTop + ((hasGlobal ? 1 : 0) + j) * LANE_H; };
  var lanesBottom = laneY(N), TL_H = lanesBottom + 24;
  svg.setAttribute("width", TL_W); svg.setAttribute("height", TL_H);
  svg.setAttribute("viewBox", "0 0 " + TL_W + " " + TL_H);
  var slider = $("slider");
  slider.style.marginLeft = (LABEL_W - 7) + "px";
  slider.style.width = (TRACK + 14) + "px";
  slider.max = END;
  function TX(tms) { return LABEL_W + (END > 0 ? tms / 1000 / END : 0) * TRACK; }

  (function buildTimeline() {
    var gBack = el("g", {}, svg), gSeg = el("g", {}, svg), gMk = el("g", {}, svg);
    // lanes
    var nl = N + (hasGlobal ? 1 : 0);
    for (var l = 0; l < nl; l++) {
      var y = lanesTop + l * LANE_H;
      el("rect", { x: 0, y: y, width: TL_W, height: LANE_H, "class": "lane-bg" + (l % 2 ? " alt" : "") }, gBack);
    }
    // time grid and axis
    var steps = [1, 2, 5, 10, 20, 30, 60, 120, 300, 600, 1200, 1800, 3600], st = steps[steps.length - 1];
    for (var i = 0; i < steps.length; i++) if (END / steps[i] <= 12) { st = steps[i]; break; }
    var ax = el("g", { "class": "axis" }, gBack);
    for (var t = 0; t <= END + 1e-9; t += st) {
      var x = TX(t * 1000);
      el("line", { x1: x, x2: x, y1: lanesTop, y2: lanesBottom, "class": "grid" }, gBack);
      el("line", { x1: x, x2: x, y1: lanesBottom, y2: lanesBottom + 4 }, ax);
      var tx = el("text", { x: x, y: lanesBottom + 16, "text-anchor": "middle" }, ax);
      tx.textContent = t + (t === 0 ? " s" : "");
    }
    if (hasGlobal) {
      var gl = el("text", { x: 6, y: lanesTop + LANE_H / 2 + 4, "class": "lane-label" }, gBack);
      gl.textContent = "faults";
    }
    // state segments
    var barY = 0.42 * LANE_H, barH = 0.46 * LANE_H;
    for (var j = 0; j < N; j++) {
      var y0 = laneY(j);
      el("circle", { cx: 10, cy: y0 + LANE_H / 2, r: 5, fill: rgb(D.colors[j]), stroke: "#222", "stroke-width": 1 }, gBack);
      var lt = el("text", { x: 20, y: y0 + LANE_H / 2 + 4, "class": "lane-label" }, gBack);
      lt.textContent = label(j);
      el("rect", { x: LABEL_W, y: y0 + barY, width: TRACK, height: barH, fill: "#fff", stroke: "#ddd" }, gSeg);
      D.segments[j].forEach(function (s) {
        var r = el("rect", { x: TX(s[0]), y: y0 + barY, width: Math.max(0.5, TX(s[1]) - TX(s[0])), height: barH,
          fill: D.state_colors[s[2]] || "#888" }, gSeg);
        var ti = el("title", {}, r);
        ti.textContent = label(j) + " " + (D.states[s[2]] || s[2]) + " " + fmt(s[0] / 1000) + "–" + fmt(s[1] / 1000) + " s";
      });
    }
    // fault bands (events without a robot: across the run)
    globalEvents.forEach(function (e) {
      if (e.k === "fault" && e.phase === "end") return;
      var x0 = TX(e.t), x1 = e.end !== undefined ? TX(e.end) : x0;
      el("line", { x1: x0, x2: x0, y1: lanesTop, y2: lanesBottom, "class": "fault-line" }, gBack);
      if (x1 > x0) el("line", { x1: x1, x2: x1, y1: lanesTop, y2: lanesBottom, "class": "fault-line" }, gBack);
    });
    // markers: one clickable <g> per event and lane
    function marker(e, lane, y) {
      var g = el("g", { "class": "marker", "data-t": e.t / 1000, "data-kind": e.k, "data-index": e.i,
        "data-lane": lane }, gMk);
      el("title", {}, g).textContent = fmt(e.t / 1000) + " s  " + e.text;
      var x = TX(e.t);
      if (e.k === "avoid") {
        el("rect", { x: x - 5, y: y + 1, width: 10, height: barY, "class": "hit" }, g);
        el("path", { d: "M" + (x - 4) + " " + (y + 3) + " L" + (x + 4) + " " + (y + 3) + " L" + x + " " + (y + barY - 1) + " Z",
          fill: "#222", "class": "shape" }, g);
      } else if (e.k === "spray") {
        el("rect", { x: x - 3, y: y + barY, width: 6, height: barH + 3, "class": "hit" }, g);
        el("line", { x1: x, x2: x, y1: y + barY + barH - 1, y2: y + barY + barH + 3, stroke: "#006d2c",
          "stroke-width": 2, "class": "shape" }, g);
      } else if (e.k === "collision") {
        el("rect", { x: x - 6, y: y + 2, width: 12, height: LANE_H - 4, "class": "hit" }, g);
        var c = y + LANE_H / 2 + 2;
        el("path", { d: "M" + (x - 5) + " " + (c - 5) + " L" + (x + 5) + " " + (c + 5) + " M" + (x + 5) + " " + (c - 5) + " L" + (x - 5) + " " + (c + 5),
          stroke: "#d62728", "stroke-width": 2.5, "class": "shape" }, g);
      } else if (e.k === "crop_damage") {
        el("rect", { x: x - 6, y: y + 2, width: 12, height: LANE_H - 4, "class": "hit" }, g);
        var cy = y + LANE_H / 2 + 2;
        el("path", { d: "M" + x + " " + (cy - 6) + " L" + (x + 5.5) + " " + (cy + 4) + " L" + (x - 5.5) + " " + (cy + 4) + " Z",
          fill: "#a50f15", stroke: "#fff", "stroke-width": 0.8, "class": "shape" }, g);
      } else if (e.k === "fault" && lane !== "global") {           // unresponsive
        el("rect", { x: x - 6, y: y + 2, width: 12, height: LANE_H - 4, "class": "hit" }, g);
        var dy = y + LANE_H / 2 + 2;
        el("path", { d: "M" + x + " " + (dy - 6) + " L" + (x + 6) + " " + dy + " L" + x + " " + (dy + 6) + " L" + (x - 6) + " " + dy + " Z",
          fill: "#c2185b", stroke: "#fff", "stroke-width": 0.8, "class": "shape" }, g);
      } else if (e.k === "fault") {
        var x1 = e.end !== undefined ? TX(e.end) : x;
        el("rect", { x: x - 3, y: y + 3, width: Math.max(6, x1 - x + 6), height: LANE_H - 6, "class": "hit" }, g);
        el("rect", { x: x, y: y + 5, width: Math.max(3, x1 - x), height: LANE_H - 10, rx: 2,
          fill: e.phase === "end" ? "#c2185b" : "rgba(194,24,91,0.28)", stroke: "#c2185b", "class": "shape" }, g);
        if (e.phase !== "end" && e.fault) {
          var fl = el("text", { x: Math.max(x, x1) + 4, y: y + LANE_H / 2 + 4, "class": "fault-label" }, g);
          fl.textContent = e.fault;
        }
      } else if (e.k === "watchdog") {
        el("rect", { x: x - 5, y: y + 2, width: 10, height: LANE_H - 4, "class": "hit" }, g);
        el("rect", { x: x - 3.5, y: y + LANE_H / 2 - 1.5, width: 7, height: 7, fill: "#636363", "class": "shape" }, g);
      } else if (e.k === "stalled") {
        el("rect", { x: x - 6, y: y + 2, width: 12, height: LANE_H - 4, "class": "hit" }, g);
        el("rect", { x: x - 2, y: y + 3, width: 4, height: LANE_H - 6, fill: "#b00", "class": "shape" }, g);
      } else if (e.k === "home") {
        el("rect", { x: x - 4, y: y + barY, width: 8, height: barH, "class": "hit" }, g);
        el("path", { d: "M" + x + " " + (y + barY + 1) + " L" + (x + 4) + " " + (y + barY + barH / 2) + " L" + x + " " + (y + barY + barH - 1) + " Z",
          fill: "#333", "class": "shape" }, g);
      } else {
        el("rect", { x: x - 4, y: y + 2, width: 8, height: LANE_H - 4, "class": "hit" }, g);
        el("circle", { cx: x, cy: y + LANE_H / 2, r: 3, fill: "#555", "class": "shape" }, g);
      }
      return g;
    }
    // the kinds drawn last are on top (and get the click)
    var order = { spray: 0, home: 1, avoid: 2, watchdog: 3, stalled: 4, fault: 5, crop_damage: 6, collision: 7 };
    D.events.slice().sort(function (a, b) { return (order[a.k] || 0) - (order[b.k] || 0) || a.t - b.t; })
      .forEach(function (e) {
        if (e.lanes.length === 0) {
          if (hasGlobal && e.k !== "home" && !(e.k === "fault" && e.phase === "end" && hasStart(e))) marker(e, "global", lanesTop);
        } else e.lanes.forEach(function (l) { marker(e, l, laneY(l)); });
      });
    function hasStart(e) {
      return D.events.some(function (s) { return s.k === "fault" && s.phase === "start" && s.end === e.t && s.fault === e.fault; });
    }
    // the current time
    el("line", { x1: LABEL_W, x2: LABEL_W, y1: lanesTop - 2, y2: lanesBottom, "class": "cursor", id: "cursor" }, svg);
  })();

  var cursorLine = $("cursor");
  svg.addEventListener("click", function (ev) {
    var m = ev.target.closest(".marker");
    if (m) { pause(); seek(parseFloat(m.getAttribute("data-t"))); }
  });
  // press and drag on the timeline (not on a marker): scrub
  var scrubbing = false;
  function timeAt(ev) {
    var r = svg.getBoundingClientRect();
    return Math.max(0, Math.min(END, (ev.clientX - r.left - LABEL_W) / TRACK * END));
  }
  svg.addEventListener("pointerdown", function (ev) {
    if (ev.target.closest(".marker")) return;
    scrubbing = true; svg.setPointerCapture(ev.pointerId); pause(); seek(timeAt(ev));
  });
  svg.addEventListener("pointermove", function (ev) { if (scrubbing) seek(timeAt(ev)); });
  svg.addEventListener("pointerup", function () { scrubbing = false; });

  // legend: states and markers
  (function () {
    var lg = $("legend");
    D.states.forEach(function (s, k) {
      var sp = document.createElement("span"), chip = textEl("span", "", "chip");
      chip.style.background = D.state_colors[k];
      sp.appendChild(chip); sp.appendChild(document.createTextNode(s.replace("_", " ")));
      lg.appendChild(sp);
    });
    var mk = [["avoidance decision", '<path d="M2 2 L12 2 L7 11 Z" fill="#222"/>'],
      ["spray", '<line x1="7" y1="3" x2="7" y2="12" stroke="#006d2c" stroke-width="2"/>'],
      ["home", '<path d="M4 2 L11 7 L4 12 Z" fill="#333"/>'],
      ["collision", '<path d="M2 2 L12 12 M12 2 L2 12" stroke="#d62728" stroke-width="2.2"/>'],
      ["crop damage", '<path d="M7 1 L12.5 11 L1.5 11 Z" fill="#a50f15"/>'],
      ["fault / unresponsive", '<rect x="1" y="3" width="12" height="8" rx="2" fill="rgba(194,24,91,0.28)" stroke="#c2185b"/>'],
      ["watchdog stop", '<rect x="3.5" y="3.5" width="7" height="7" fill="#636363"/>'],
      ["stalled", '<rect x="5" y="1" width="4" height="12" fill="#b00"/>']];
    mk.forEach(function (m) {
      var sp = document.createElement("span");
      sp.innerHTML = '<svg width="14" height="14">' + m[1] + "</svg>";
      sp.appendChild(document.createTextNode(m[0]));
      lg.appendChild(sp);
    });
  })();

  // ---------------------------------------------------------------- control
  var playing = false, speed = 10, last = null;
  var playBtn = $("play"), speedSel = $("speed");
  function render() {
    var tms = cur * 1000 + 1e-6;
    idx = Math.max(0, lastLE(D.t_ms, tms));
    updateDecisions(tms);
    draw();
    updatePanel(tms);
    updateRecent(tms);
    set($("clock"), "t = " + fmt(cur) + " s / " + fmt(END) + " s");
    var x = TX(cur * 1000);
    cursorLine.setAttribute("x1", x); cursorLine.setAttribute("x2", x);
  }
  function seek(t) {
    t = Number(t);
    if (!isFinite(t)) return cur;
    cur = Math.max(0, Math.min(END, t));
    if (Number(slider.value) !== cur) slider.value = cur;
    render();
    return cur;
  }
  function frame(now) {
    if (!playing) return;
    if (last !== null) {
      var t = cur + (now - last) / 1000 * speed;
      if (t >= END) { seek(END); pause(); return; }
      seek(t);
    }
    last = now;
    requestAnimationFrame(frame);
  }
  function play() {
    if (playing) return;
    if (cur >= END) seek(0);
    playing = true; last = null;
    playBtn.innerHTML = "&#10073;&#10073; Pause";
    requestAnimationFrame(frame);
  }
  function pause() {
    playing = false; last = null;
    playBtn.innerHTML = "&#9654; Play";
  }
  playBtn.addEventListener("click", function () { if (playing) pause(); else play(); });
  speedSel.addEventListener("change", function () { speed = parseFloat(speedSel.value) || 1; });
  speed = parseFloat(speedSel.value) || 10;
  slider.addEventListener("input", function () { seek(parseFloat(slider.value)); });
  slider.addEventListener("pointerdown", function () { pause(); });
  document.addEventListener("keydown", function (ev) {
    var tag = (ev.target && ev.target.tagName) || "";
    if (tag === "SELECT" || tag === "INPUT" && ev.target !== slider) return;
    if (tag === "BUTTON" && ev.key === " ") return;          // the button's own click
    if (ev.key === " ") { ev.preventDefault(); if (playing) pause(); else play(); }
    else if (ev.target !== slider && (ev.key === "ArrowRight" || ev.key === "ArrowLeft")) {
      ev.preventDefault(); pause();
      var k = Math.max(0, Math.min(T - 1, idx + (ev.key === "ArrowRight" ? 1 : -1)));
      seek(D.t_ms[k] / 1000);
    }
  });

  window.replay = {
    seek: seek,
    time: function () { return cur; },
    play: play,
    pause: pause,
    playing: function () { return playing; },
    // CSS pixels in the viewport (the page when it is not scrolled)
    toPixel: function (x, y) {
      var r = canvas.getBoundingClientRect();
      return [r.left + X(x * 1000), r.top + Y(y * 1000)];
    },
    robotColor: function (i) { return D.colors[i].slice(); },
    ready: false,
    data: D
  };
  seek(0);
  window.replay.ready = true;
})();
