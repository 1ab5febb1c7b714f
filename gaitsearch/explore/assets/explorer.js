/* The explorer page's script: the slider, the fragment (#lam=VALUE), the readouts, the maps and
   the crawler.  It reads the table and the fields that gaitsearch wrote into this file
   (#explorer-data) and the figures' specifications (#explorer-figures); Plotly draws. */
(function () {
  "use strict";
  var D = JSON.parse(document.getElementById("explorer-data").textContent);
  var FIG = JSON.parse(document.getElementById("explorer-figures").textContent);
  var T = D.table, N = T.lam.length;
  var MAP_COLUMNS = 48, PERIODS = 3, FRAMES_PER_PERIOD = 24, FPS = 12;
  var CONFIG = {displaylogo: false, responsive: true};
  var slider = document.getElementById("lam-slider");
  var readout = document.getElementById("readout");
  var statusLine = document.getElementById("status");
  var details = document.getElementById("details");
  var playButton = document.getElementById("play");
  var epsSelect = document.getElementById("eps");
  var clock = document.getElementById("clock");
  var MARKER = FIG.p2.data.length - 2;        // the trace of the chosen-lambda marker
  var state = {index: null, view: "optimum", frame: 0, timer: null, crawler: null};

  // --- numbers ------------------------------------------------------------------------------
  function fmtLam(x) {
    if (x === 0) return "0";
    var e = Math.floor(Math.log10(x) + 1e-12);
    if (x >= 1e-3 && x < 1e4) return String(Number(x.toPrecision(5)));
    if (Math.abs(x / Math.pow(10, e) - 1) < 1e-12) return "1e" + e;
    var m = Number((x / Math.pow(10, e)).toPrecision(5));
    return String(m) + "e" + e;
  }
  // n significant digits, in exponent form outside [1e-3, 1e6)
  function sig(x, n) {
    if (x === null || x === undefined) return "n/a";
    if (x !== 0 && (Math.abs(x) < 1e-3 || Math.abs(x) >= 1e6)) {
      var t = x.toExponential(n - 1).split("e");
      return t[0] + "e" + Number(t[1]);
    }
    return x.toPrecision(n);
  }
  function pct(x) { return (100 * x).toFixed(2) + " %"; }
  function sliderX(lam) { return lam > 0 ? Math.log10(lam) : D.zero_at; }
  function nearest(lam) {
    var x = sliderX(lam), best = 0;
    for (var i = 1; i < N; i++) if (Math.abs(D.x[i] - x) < Math.abs(D.x[best] - x)) best = i;
    return best;
  }
  function parseFragment(hash) {
    var text = hash.replace(/^#/, "");
    if (text === "") return {empty: true};
    var m = /^lam=(.*)$/.exec(text);
    var raw = m ? decodeURIComponent(m[1]) : text;
    if (!m || !/^\s*[+]?(\d+\.?\d*|\.\d+)([eE][+-]?\d+)?\s*$/.test(raw))
      return {error: "the fragment \u2018#" + text + "\u2019 is not of the form #lam=VALUE " +
                     "with VALUE a number in [0, 1e12]"};
    var lam = Number(raw);
    if (!(lam >= 0 && lam <= D.lam_max))
      return {error: "\u03bb = " + raw + " in the fragment is outside [0, 1e12]"};
    return {lam: lam};
  }

  // --- fields -------------------------------------------------------------------------------
  // a field's value at cell j and phase tau (t/T): sum_k Re(C_kj e^{2 pi i k tau})
  function synth(h, j, tau) {
    var v = 0;
    for (var k = 0; k < h.re.length; k++) {
      var a = 2 * Math.PI * (k + 1) * tau;
      v += h.re[k][j] * Math.cos(a) - h.im[k][j] * Math.sin(a);
    }
    return v * h.scale;
  }
  function mapOf(h, n) {
    var taus = [], z = [], big = 0;
    for (var m = 0; m < MAP_COLUMNS; m++) taus.push((m + 0.5) / MAP_COLUMNS);
    for (var j = 0; j < n; j++) {
      var row = [];
      for (m = 0; m < MAP_COLUMNS; m++) {
        var v = synth(h, j, taus[m]);
        row.push(v);
        big = Math.max(big, Math.abs(v));
      }
      z.push(row);
    }
    return {x: taus, z: z, big: big > 0 ? big : 1};
  }
  // the centre's position X(tau) for V = eps V1 + eps^2 P2 (exact for the harmonics)
  function position(f, eps, tau) {
    var T = f.period, X = eps * eps * f.V.mean * tau * T;
    for (var k = 0; k < f.V.re.length; k++) {
      var w = 2 * Math.PI * (k + 1) / T, a = 2 * Math.PI * (k + 1) * tau;
      // Re(V_k (e^{ia} - 1) / (i w))
      X += eps * (f.V.re[k] * Math.sin(a) + f.V.im[k] * (Math.cos(a) - 1)) / w;
    }
    return X;
  }

  // --- drawing ------------------------------------------------------------------------------
  function copy(o) { return JSON.parse(JSON.stringify(o)); }
  function shown() {
    if (state.view !== "optimum") return D.gaits[state.view].fields;
    return state.index === null ? null : D.fields[state.index];
  }
  function shownName() {
    if (state.view !== "optimum") {
      var g = D.gaits[state.view];
      return "your gait " + g.name + " at \u03bb = " + fmtLam(g.lam);
    }
    return "the optimum at \u03bb = " + fmtLam(T.lam[state.index]);
  }
  function drawMaps() {
    var f = shown();
    ["s", "u", "q"].forEach(function (name) {
      var spec = FIG[name], layout = copy(spec.layout), trace = copy(spec.data[0]);
      if (f === null) {
        trace.z = [[]];
        layout.title.text = spec.layout.title.text + " (no \u03bb selected)";
      } else {
        var map = mapOf(f[name], f.y.length);
        trace.x = map.x; trace.z = map.z; trace.zmin = -map.big; trace.zmax = map.big;
        layout.yaxis.tickvals = f.ticks.vals; layout.yaxis.ticktext = f.ticks.text;
        layout.yaxis.range = [-0.5, f.y.length - 0.5];
      }
      Plotly.react("fig-" + name, [trace], layout, CONFIG);
    });
    document.getElementById("maps-title").textContent = f === null ?
      "Space-time maps: no \u03bb selected" : "Space-time maps of " + shownName();
    document.getElementById("maps-note").textContent = f === null ? "" :
      "Rows: the " + f.y.length + " cells of the graded grid (the edges at top and bottom; " +
      "ticks mark y and the distances 10^-k from the edges), one period across; " +
      "the density is \u03c1/\u03c1\u0303 = 1 + \u03b5 q1 to first order in \u03b5.";
  }
  function prepareCrawler() {
    var f = shown();
    if (f === null) {
      state.crawler = null;
      var empty = copy(FIG.crawler.data);
      empty.forEach(function (tr) { tr.x = []; tr.y = tr.type === "heatmap" ? [] : []; });
      empty[0].z = [[]];
      var blank = copy(FIG.crawler.layout);
      blank.title = {text: "The crawler: no \u03bb selected", font: {size: 13}};
      Plotly.react("fig-crawler", empty, blank, CONFIG);
      clock.textContent = "";
      return;
    }
    var eps = Number(epsSelect.value), n = f.y.length, frames = PERIODS * FRAMES_PER_PERIOD;
    var rho = [], lo = Infinity, hi = -Infinity, X = [], taus = [];
    for (var i = 0; i < frames; i++) {
      var tau = i / FRAMES_PER_PERIOD, r = [];
      for (var j = 0; j < n; j++) {
        var v = 1 + eps * synth(f.q, j, tau);
        r.push(v); lo = Math.min(lo, v); hi = Math.max(hi, v);
      }
      rho.push(r); taus.push(tau); X.push(position(f, eps, tau));
    }
    var fine = [], Xf = [];
    for (i = 0; i <= 60 * PERIODS; i++) { fine.push(i / 60); Xf.push(position(f, eps, i / 60)); }
    state.crawler = {f: f, rho: rho, lo: lo, hi: hi, X: X, taus: taus, fine: fine, Xf: Xf};
    var spec = FIG.crawler, layout = copy(spec.layout), data = copy(spec.data);
    var pad = 0.05 * Math.max(hi - lo, 1e-9);
    layout.yaxis2.range = [lo - pad, hi + pad];
    layout.xaxis2.tickvals = f.ticks.vals; layout.xaxis2.ticktext = f.ticks.text;
    layout.xaxis2.range = [-0.5, n - 0.5];
    var xlo = Math.min.apply(null, Xf), xhi = Math.max.apply(null, Xf), xpad = 0.08 * (xhi - xlo + 1e-12);
    layout.yaxis3.range = [xlo - xpad, xhi + xpad];
    layout.xaxis3.range = [-0.02 * PERIODS, 1.02 * PERIODS];
    layout.title = {text: "The crawler: " + shownName() + ", \u03b5 = " + eps, font: {size: 13}};
    data[0].zmin = lo; data[0].zmax = hi;
    data[2].x = fine; data[2].y = Xf;
    var fr = frameOf(state.crawler, state.frame);
    data[0].x = fr.xs; data[0].z = [fr.rho];
    data[1].x = fr.cells; data[1].y = fr.rho;
    data[3].x = [fr.tau]; data[3].y = [fr.X];
    layout.xaxis.range = fr.range;
    // fixed ranges over the whole movie: no axis is fitted to one frame
    ["xaxis", "xaxis2", "yaxis2", "xaxis3", "yaxis3"].forEach(function (a) {
      layout[a].autorange = false;
    });
    Plotly.react("fig-crawler", data, layout, CONFIG);
    showClock(fr);
  }
  // frame i of the crawler: the body's lab coordinates and density, the cells, t/T and X; the
  // lab axis follows the body, so that its ticks show the motion
  function frameOf(c, i) {
    i = i % c.taus.length;
    var n = c.f.y.length, xs = [], cells = [];
    for (var j = 0; j < n; j++) { xs.push(c.X[i] + c.f.y[j]); cells.push(j); }
    return {xs: xs, cells: cells, rho: c.rho[i], tau: c.taus[i], X: c.X[i],
            range: [c.X[i] - 0.7, c.X[i] + 0.7]};
  }
  function showClock(fr) {
    clock.textContent = "t/T = " + fr.tau.toFixed(3) + ",  X = " + fr.X.toExponential(3);
  }
  // one redraw a frame: the body (trace 0), the density (1) and the clock's marker (3)
  function drawFrame() {
    var c = state.crawler;
    if (c === null) return;
    var fr = frameOf(c, state.frame);
    Plotly.update("fig-crawler",
                  {x: [fr.xs, fr.cells, [fr.tau]], y: [undefined, fr.rho, [fr.X]],
                   z: [[fr.rho], undefined, undefined]},
                  {"xaxis.range": fr.range}, [0, 1, 3]);
    showClock(fr);
  }
  function play(on) {
    if (state.timer !== null) { clearInterval(state.timer); state.timer = null; }
    if (on && state.crawler !== null) {
      state.timer = setInterval(function () { state.frame += 1; drawFrame(); }, 1000 / FPS);
    }
    playButton.textContent = state.timer !== null ? "Pause" : "Play";
    playButton.setAttribute("aria-pressed", state.timer !== null ? "true" : "false");
  }

  function row(label, value) {
    return "<tr><th>" + label + "</th><td>" + value + "</td></tr>";
  }
  function drawDetails() {
    if (state.index === null) {
      details.innerHTML = "<h2>Readouts</h2><p>No \u03bb is selected.</p>";
      return;
    }
    var i = state.index, lam = T.lam[i];
    var A = T.amplitude_mech[i] + T.amplitude_chem[i];
    var theta = T.theta_s[i];
    details.innerHTML = "<h2>Readouts at \u03bb = " + fmtLam(lam) + "</h2><table>" +
      row("P2* (continuum optimum)", sig(T.P2[i], 8)) +
      row("its error estimate", sig(T.P2_error[i], 2) + " (" + sig(T.P2_error[i] / T.P2[i], 2) +
          " relative)") +
      row("certified optimum of the finest space", sig(T.P2_discrete[i], 8) +
          " (degree p = " + T.p[i] + ")") +
      row("8-coefficient ansatz", sig(T.P2_ansatz[i], 6) + "; P2*/ansatz = " +
          sig(T.P2[i] / T.P2_ansatz[i], 4)) +
      row("mechanical share of the amplitude \u27e8f1\u00b2\u27e9", pct(T.amplitude_mech[i] / A)) +
      row("chemical share of the amplitude \u27e8u1\u00b2\u27e9", pct(T.amplitude_chem[i] / A)) +
      row("cost C2 = C2,mech + C2,chem", sig(T.C2_mech[i], 4) + " + " + sig(T.C2_chem[i], 4)) +
      row("\u03b8 of s1 (travelling " + sig(D.theta_travelling, 4) + ", standing 0)",
          theta === null ? "n/a" : sig(theta, 4)) +
      row("travelling fraction of s1 (1 travelling, 0 standing)",
          T.travelling_s[i] === null ? "n/a" : sig(T.travelling_s[i], 4)) +
      row("edge layer: a quarter of the amplitude within", sig(T.edge_width[i], 3) +
          " of the edges" + (lam > 0 ? " (\u03bb<sup>\u22121/2</sup> = " +
          sig(Math.pow(lam, -0.5), 3) + ")" : "")) +
      "</table>";
  }
  function drawMarker() {
    var x = state.index === null ? [] : [D.x[state.index]];
    var y = state.index === null ? [] : [T.P2[state.index]];
    Plotly.restyle("fig-p2", {x: [x], y: [y]}, [MARKER]);
  }

  // --- selection ----------------------------------------------------------------------------
  function select(i, fromSlider) {
    state.index = i;
    var lam = T.lam[i];
    readout.textContent = "\u03bb = " + fmtLam(lam) + ", P2* = " + T.P2[i].toPrecision(5) +
      " (error estimate " + sig(T.P2_error[i], 2) + ")";
    statusLine.textContent = "";
    slider.classList.remove("none");
    slider.value = String(D.x[i]);
    if (fromSlider) history.replaceState(null, "", "#lam=" + fmtLam(lam));
    redraw();
  }
  function selectNothing(message) {
    state.index = null;
    readout.textContent = "no \u03bb selected";
    slider.classList.add("none");
    statusLine.textContent = message + "; nothing is selected (move the slider to choose).";
    redraw();
  }
  function redraw() {
    drawMarker(); drawDetails(); drawMaps();
    var playing = state.timer !== null;
    prepareCrawler();
    if (state.crawler === null) play(false); else if (playing) play(true);
  }
  function fromFragment() {
    var f = parseFragment(location.hash);
    if (f.empty) select(nearest(D.default_lam), false);
    else if (f.error) selectNothing(f.error);
    else select(nearest(f.lam), false);
  }

  // --- the user's gaits ---------------------------------------------------------------------
  function drawGaits() {
    if (!D.gaits.length) return;
    var box = document.getElementById("gaits");
    box.hidden = false;
    var html = "<h2>Your gaits (evaluated when this page was written)</h2>" +
      "<p class='note'>P2 and the amplitude scaled to C2 = 1/2 (both are quadratic in the " +
      "control); P2* is the continuum optimum at the gait's own \u03bb.</p><table><tr>" +
      "<th>show</th><th>gait</th><th>\u03bb</th><th>P2</th><th>C2</th><th>P2 at C2 = 1/2</th>" +
      "<th>amplitude at C2 = 1/2</th><th>P2*(\u03bb)</th><th>P2 / P2*</th></tr>" +
      "<tr><td><input type='radio' name='view' value='optimum' checked " +
      "aria-label='show the optimum'></td><td colspan='8'>the optimum at the chosen \u03bb" +
      "</td></tr>";
    D.gaits.forEach(function (g, k) {
      html += "<tr><td><input type='radio' name='view' value='" + k + "' aria-label='show " +
        g.name + "'></td><td>" + g.name + "</td><td>" + fmtLam(g.lam) + "</td><td>" +
        sig(g.P2, 6) + "</td><td>" + sig(g.C2, 4) + "</td><td>" + sig(g.P2_scaled, 6) +
        "</td><td>" + sig(g.amplitude_scaled, 4) + "</td><td>" + sig(g.P2_opt, 6) + "</td><td>" +
        sig(g.P2_scaled / g.P2_opt, 4) + "</td></tr>";
    });
    box.innerHTML = html + "</table>";
    box.addEventListener("change", function (ev) {
      state.view = ev.target.value === "optimum" ? "optimum" : Number(ev.target.value);
      redraw();
    });
  }

  // --- start --------------------------------------------------------------------------------
  function sliderTicks() {
    var box = document.getElementById("slider-ticks"), lo = Number(slider.min),
        hi = Number(slider.max), html = "";
    [[D.zero_at, "0"], [-2, "10\u207b\u00b2"], [0, "1"], [2, "10\u00b2"], [4, "10\u2074"],
     [6, "10\u2076"], [8, "10\u2078"], [10, "10\u00b9\u2070"], [12, "10\u00b9\u00b2"]]
      .forEach(function (t) {
        html += "<span style='left:" + (100 * (t[0] - lo) / (hi - lo)) + "%'>" + t[1] + "</span>";
      });
    box.innerHTML = html;
  }
  function start() {
    slider.min = String(D.zero_at);
    sliderTicks();
    Plotly.newPlot("fig-p2", FIG.p2.data, FIG.p2.layout, CONFIG);
    Plotly.newPlot("fig-crawler", FIG.crawler.data, FIG.crawler.layout, CONFIG);
    drawGaits();
    var prov = D.provenance;
    document.getElementById("provenance").textContent = "Table: " + N + " values of \u03bb, " +
      "the continuum optimum at the package's default settings (" + (prov.script || "?") +
      ", " + (prov.code_version || "?") + ", written " + (prov.written || "?") + ").";
    slider.addEventListener("input", function () { select(nearest(
      Number(slider.value) <= D.zero_at ? 0 : Math.pow(10, Number(slider.value))), true); });
    window.addEventListener("hashchange", fromFragment);
    playButton.addEventListener("click", function () { play(state.timer === null); });
    epsSelect.addEventListener("change", function () { redraw(); });
    fromFragment();
    document.body.setAttribute("data-ready", "true");
  }
  start();
})();
