// refshade's offline viewer (src/viewer/viewer.js, inlined into every case page).
// The page's data (src/viewer/data.rs): planes of numbers, byte-shuffled, zlib-deflated,
// base64; the images as f32 (exact), the maps as binary16, masks as bytes.
(function () {
  'use strict';
  var body = document.body;
  window.addEventListener('error', function (e) {
    body.setAttribute('data-viewer', 'error: ' + (e.message || e));
  });
  var D = JSON.parse(document.getElementById('refshade-data').textContent);
  var W = D.width, H = D.height, N = W * H;
  var $ = function (id) { return document.getElementById(id); };

  // --- data -------------------------------------------------------------------------------
  function bytesOf(b64) {
    var s = atob(b64), out = new Uint8Array(s.length);
    for (var i = 0; i < s.length; i++) out[i] = s.charCodeAt(i);
    return out;
  }
  function inflate(bytes) {
    var ds = new DecompressionStream('deflate');
    return new Response(new Blob([bytes]).stream().pipeThrough(ds)).arrayBuffer()
      .then(function (b) { return new Uint8Array(b); });
  }
  function unshuffle(b, width) {
    var n = b.length / width, out = new Uint8Array(b.length);
    for (var k = 0; k < width; k++) {
      var src = k * n;
      for (var i = 0; i < n; i++) out[i * width + k] = b[src + i];
    }
    return out;
  }
  var HALF = null;
  function halfTable() {
    if (HALF) return HALF;
    HALF = new Float32Array(65536);
    for (var h = 0; h < 65536; h++) {
      var s = h & 0x8000 ? -1 : 1, e = (h >> 10) & 31, m = h & 1023;
      HALF[h] = e === 0 ? s * m * Math.pow(2, -24)
        : e === 31 ? (m ? NaN : s * Infinity)
        : s * (1 + m / 1024) * Math.pow(2, e - 15);
    }
    return HALF;
  }
  var WIDTH = { f32: 4, f16: 2, u8: 1 };
  // the running sum of the stored differences, wrapping at the integers' width (the
  // typed array's store does the wrap)
  function undelta(a) {
    for (var i = 1; i < a.length; i++) a[i] = a[i] + a[i - 1];
    return a;
  }
  function plane(p) {
    return inflate(bytesOf(p.data)).then(function (raw) {
      var b = unshuffle(raw, WIDTH[p.storage]);
      if (p.storage === 'f32') { undelta(new Uint32Array(b.buffer)); return new Float32Array(b.buffer); }
      if (p.storage === 'u8') return undelta(b);
      var u = undelta(new Uint16Array(b.buffer)), t = halfTable(), f = new Float32Array(u.length);
      for (var i = 0; i < u.length; i++) f[i] = t[u[i]];
      return f;
    });
  }

  // --- state ------------------------------------------------------------------------------
  var S = {
    mode: 'flip',          // flip | side | split
    shown: 'test',         // in flip mode: test | reference | a layer's name
    layer: D.layers.length ? D.layers[0].name : null, // the third pane of side by side
    ev: D.exposure_ev,     // exposure, in stops: values shown × 2^ev
    transfer: 'srgb',      // srgb | linear
    grid: true,
    split: 0.5,
    scale: 1, ox: 0, oy: 0, // image pixel (x, y) is drawn at (ox + s·x, oy + s·y)
    hover: null,           // [x, y] under the cursor (or the last jumped-to pixel)
    jump: -1,              // index into D.largest
    flicker: null
  };
  var img = {};   // test, reference: Float32Array planar RGB
  var lay = {};   // name -> values
  var src = {};   // name -> canvas of W × H, display colours

  // --- display ----------------------------------------------------------------------------
  function oetf(v) { return v <= 0.0031308 ? 12.92 * v : 1.055 * Math.pow(v, 1 / 2.4) - 0.055; }
  // the 8-bit code shown for linear value v: v·2^ev, clamped to [0, 1], through the transfer
  function code(v) {
    var x = v * Math.pow(2, S.ev);
    x = x > 0 ? (x < 1 ? x : 1) : 0;
    if (S.transfer === 'srgb') x = oetf(x);
    return Math.round(255 * x);
  }
  function canvasOf() {
    var c = document.createElement('canvas');
    c.width = W; c.height = H;
    return c;
  }
  function paintImage(name) {
    var v = img[name], c = src[name] || (src[name] = canvasOf());
    var ctx = c.getContext('2d'), id = ctx.createImageData(W, H), d = id.data;
    var gain = Math.pow(2, S.ev), srgb = S.transfer === 'srgb';
    for (var i = 0; i < N; i++) {
      for (var k = 0; k < 3; k++) {
        var x = v[k * N + i] * gain;
        x = x > 0 ? (x < 1 ? x : 1) : 0;
        if (srgb) x = oetf(x);
        d[4 * i + k] = Math.round(255 * x);
      }
      d[4 * i + 3] = 255;
    }
    ctx.putImageData(id, 0, 0);
  }
  function paintLayer(L) {
    var v = lay[L.name], c = src[L.name] = canvasOf();
    var ctx = c.getContext('2d'), id = ctx.createImageData(W, H), d = id.data;
    var col = L.colours, t = col.table, n = t.length / 3;
    for (var i = 0; i < N; i++) {
      var j, x = v[i];
      if (col.kind === 'scale') {
        if (x !== x) { d[4 * i + 3] = 255; continue; } // NaN: black
        j = Math.floor((x - col.lo) / (col.hi - col.lo) * 256);
        if (!(j >= 0)) j = 0;
        if (j > 255) j = 255;
      } else {
        j = x < n ? x : n - 1;
      }
      d[4 * i] = t[3 * j]; d[4 * i + 1] = t[3 * j + 1]; d[4 * i + 2] = t[3 * j + 2];
      d[4 * i + 3] = 255;
    }
    ctx.putImageData(id, 0, 0);
  }

  // --- panes ------------------------------------------------------------------------------
  var panes = [];
  function paneSources() {
    if (S.mode === 'side') return ['test', 'reference', S.layer || 'reference'];
    if (S.mode === 'split') return ['split'];
    return [S.shown];
  }
  function titleOf(name) {
    if (name === 'test') return 'test';
    if (name === 'reference') return 'reference';
    if (name === 'split') return 'test | reference';
    var L = D.layers.filter(function (l) { return l.name === name; })[0];
    return L ? L.title : name;
  }
  function layout() {
    var box = $('panes'), names = paneSources();
    var avail = Math.max(320, box.clientWidth || window.innerWidth - 40);
    var gap = 8, count = names.length;
    var pw = Math.floor((avail - gap * (count - 1)) / count);
    // as tall as the window leaves under the panes' top (at least 240 px), no taller than the
    // image at the panes' width needs
    var top = box.getBoundingClientRect().top + window.scrollY;
    var ph = Math.max(240, Math.min(Math.round(window.innerHeight - top - 56), Math.round(pw * H / W) + 2));
    if (panes.length !== count || panes[0].w !== pw || panes[0].h !== ph) {
      box.innerHTML = '';
      panes = names.map(function (_, i) {
        var fig = document.createElement('figure');
        var cap = document.createElement('figcaption');
        var c = document.createElement('canvas');
        c.width = pw; c.height = ph; c.className = 'pane';
        c.setAttribute('data-pane', String(i));
        fig.appendChild(cap); fig.appendChild(c); box.appendChild(fig);
        attach(c);
        return { canvas: c, caption: cap, w: pw, h: ph };
      });
    }
    names.forEach(function (n, i) {
      panes[i].source = n;
      panes[i].caption.textContent = titleOf(n);
    });
  }
  function fit() {
    var p = panes[0];
    S.scale = Math.min(p.w / W, p.h / H);
    S.ox = (p.w - S.scale * W) / 2;
    S.oy = (p.h - S.scale * H) / 2;
  }
  function draw() {
    panes.forEach(function (p) {
      var ctx = p.canvas.getContext('2d');
      ctx.setTransform(1, 0, 0, 1, 0, 0);
      ctx.fillStyle = '#777';
      ctx.fillRect(0, 0, p.w, p.h);
      ctx.imageSmoothingEnabled = false;
      ctx.setTransform(S.scale, 0, 0, S.scale, S.ox, S.oy);
      if (p.source === 'split') {
        var cut = S.split * W;
        ctx.drawImage(src.test, 0, 0, Math.round(cut), H, 0, 0, Math.round(cut), H);
        ctx.drawImage(src.reference, Math.round(cut), 0, W - Math.round(cut), H, Math.round(cut), 0, W - Math.round(cut), H);
        ctx.setTransform(1, 0, 0, 1, 0, 0);
        ctx.fillStyle = '#ff0';
        ctx.fillRect(Math.round(S.ox + S.scale * Math.round(cut)) - 1, 0, 2, p.h);
      } else {
        ctx.drawImage(src[p.source], 0, 0);
      }
      ctx.setTransform(1, 0, 0, 1, 0, 0);
      if (S.grid && S.scale >= 8) grid(ctx, p);
      if (S.hover) mark(ctx, S.hover, '#0ff');
    });
    $('zoom').textContent = (S.scale >= 1 ? S.scale.toFixed(S.scale < 10 ? 2 : 0) : S.scale.toFixed(3)) + '×';
  }
  function grid(ctx, p) {
    var x0 = Math.max(0, Math.floor(-S.ox / S.scale)), x1 = Math.min(W, Math.ceil((p.w - S.ox) / S.scale));
    var y0 = Math.max(0, Math.floor(-S.oy / S.scale)), y1 = Math.min(H, Math.ceil((p.h - S.oy) / S.scale));
    ctx.strokeStyle = 'rgba(128,128,128,0.6)';
    ctx.lineWidth = 1;
    ctx.beginPath();
    for (var x = x0; x <= x1; x++) {
      var sx = Math.round(S.ox + S.scale * x) + 0.5;
      ctx.moveTo(sx, Math.max(0, S.oy)); ctx.lineTo(sx, Math.min(p.h, S.oy + S.scale * H));
    }
    for (var y = y0; y <= y1; y++) {
      var sy = Math.round(S.oy + S.scale * y) + 0.5;
      ctx.moveTo(Math.max(0, S.ox), sy); ctx.lineTo(Math.min(p.w, S.ox + S.scale * W), sy);
    }
    ctx.stroke();
  }
  function mark(ctx, at, colour) {
    var s = Math.max(S.scale, 3);
    ctx.strokeStyle = colour;
    ctx.lineWidth = 1.5;
    ctx.strokeRect(S.ox + S.scale * (at[0] + 0.5) - s / 2 - 1.5, S.oy + S.scale * (at[1] + 0.5) - s / 2 - 1.5, s + 3, s + 3);
  }

  // --- the pixel readout ------------------------------------------------------------------
  function fmt(v) {
    if (v !== v) return 'NaN';
    if (!isFinite(v)) return v > 0 ? '+inf' : '-inf';
    return v === 0 ? '0' : v.toPrecision(7);
  }
  function rgb(v, i) { return [v[i], v[N + i], v[2 * N + i]]; }
  function readout() {
    var r = $('readout');
    if (!S.hover) { r.textContent = 'hover over the image for a pixel\'s values'; return; }
    var x = S.hover[0], y = S.hover[1], i = y * W + x;
    var t = rgb(img.test, i), f = rgb(img.reference, i);
    var d = t.map(function (a, k) { return Math.fround(a - f[k]); });
    var rows = [['pixel', 'x ' + x + ', y ' + y]];
    rows.push(['test', t.map(fmt).join('  ')]);
    rows.push(['reference', f.map(fmt).join('  ')]);
    rows.push(['test − ref', d.map(fmt).join('  ')]);
    D.layers.forEach(function (L) {
      var v = lay[L.name][i], s;
      if (L.colours.kind === 'index') s = L.colours.names[Math.min(v, L.colours.names.length - 1)] || String(v);
      else s = v === 0 ? '0' : (v !== v ? '— (no data here)' : v.toPrecision(4));
      rows.push([L.name.replace(/_/g, ' '), s, L.title + ': ' + L.caption]);
    });
    r.innerHTML = '';
    rows.forEach(function (row) {
      var tr = document.createElement('tr');
      row.slice(0, 2).forEach(function (c, k) {
        var td = document.createElement(k ? 'td' : 'th');
        td.textContent = c;
        tr.appendChild(td);
      });
      if (row[2]) tr.title = row[2];
      tr.setAttribute('data-row', row[0]);
      r.appendChild(tr);
    });
  }
  function pixelAt(canvas, ev) {
    var b = canvas.getBoundingClientRect();
    var mx = (ev.clientX - b.left) * canvas.width / b.width, my = (ev.clientY - b.top) * canvas.height / b.height;
    return [mx, my, Math.floor((mx - S.ox) / S.scale), Math.floor((my - S.oy) / S.scale)];
  }

  // --- interaction ------------------------------------------------------------------------
  var drag = null;
  function attach(c) {
    c.addEventListener('mousemove', function (ev) {
      var p = pixelAt(c, ev);
      if (drag) {
        S.ox = drag.ox + (p[0] - drag.x); S.oy = drag.oy + (p[1] - drag.y);
      }
      if (p[2] >= 0 && p[2] < W && p[3] >= 0 && p[3] < H) S.hover = [p[2], p[3]];
      readout(); draw();
    });
    c.addEventListener('mousedown', function (ev) {
      var p = pixelAt(c, ev);
      drag = { x: p[0], y: p[1], ox: S.ox, oy: S.oy };
    });
    c.addEventListener('wheel', function (ev) {
      ev.preventDefault();
      var p = pixelAt(c, ev);
      zoomAbout(ev.deltaY < 0 ? Math.SQRT2 : Math.SQRT1_2, p[0], p[1]);
    }, { passive: false });
  }
  window.addEventListener('mouseup', function () { drag = null; });
  function zoomAbout(factor, sx, sy) {
    var s = Math.min(256, Math.max(1 / 64, S.scale * factor));
    S.ox = sx - (sx - S.ox) * s / S.scale;
    S.oy = sy - (sy - S.oy) * s / S.scale;
    S.scale = s;
    draw();
  }
  function centre() { return [panes[0].w / 2, panes[0].h / 2]; }
  // shows pixel (x, y) at the panes' centre, `scale` screen pixels per image pixel
  function zoomTo(x, y, scale) {
    S.scale = scale;
    var c = centre();
    S.ox = c[0] - S.scale * (x + 0.5);
    S.oy = c[1] - S.scale * (y + 0.5);
    S.hover = [x, y];
    readout(); draw();
  }
  function jump(step) {
    if (!D.largest.length) return;
    S.jump = (S.jump + step + D.largest.length) % D.largest.length;
    var at = D.largest[S.jump];
    zoomTo(at[0], at[1], Math.max(S.scale, 16));
    $('jump-at').textContent = (S.jump + 1) + ' of ' + D.largest.length + ': x ' + at[0] + ', y ' + at[1];
  }
  function setMode(m) {
    S.mode = m;
    ['flip', 'side', 'split'].forEach(function (k) { $('mode-' + k).classList.toggle('on', k === m); });
    $('split-box').hidden = m !== 'split';
    var keep = panes.length ? [S.scale, S.ox, S.oy, panes[0].w, panes[0].h] : null;
    layout();
    if (keep && keep[3] === panes[0].w && keep[4] === panes[0].h) { S.scale = keep[0]; S.ox = keep[1]; S.oy = keep[2]; }
    else if (keep) {
      // keep the pixel at the centre, and the magnification
      var cx = (keep[3] / 2 - keep[1]) / keep[0], cy = (keep[4] / 2 - keep[2]) / keep[0];
      S.scale = keep[0];
      S.ox = panes[0].w / 2 - S.scale * cx; S.oy = panes[0].h / 2 - S.scale * cy;
    } else fit();
    draw();
  }
  function show(name) {
    S.shown = name;
    if (name !== 'test' && name !== 'reference') S.layer = name;
    if (S.mode !== 'flip') setMode('flip');
    layout(); draw(); buttons();
  }
  function flip() {
    show(S.shown === 'test' ? 'reference' : 'test');
  }
  function buttons() {
    Array.prototype.forEach.call(document.querySelectorAll('[data-show]'), function (b) {
      b.classList.toggle('on', S.mode === 'flip' && b.getAttribute('data-show') === S.shown);
    });
    $('layer').value = S.layer || '';
  }
  function setExposure(ev) {
    S.ev = Math.max(-20, Math.min(20, ev));
    $('ev').value = String(S.ev);
    var gain = Math.pow(2, S.ev);
    $('ev-text').textContent = (S.ev >= 0 ? '+' : '') + S.ev.toFixed(2) + ' EV (×' + (gain >= 100 || gain < 0.01 ? gain.toExponential(2) : +gain.toPrecision(4)) + ')';
    $('display').textContent = 'shown: linear value × 2^' + S.ev.toFixed(2) + ', clamped to [0, 1], ' +
      (S.transfer === 'srgb' ? 'through the sRGB OETF' : 'as is (linear: darker than the light on an sRGB screen)') + ', 8 bits';
    paintImage('test'); paintImage('reference');
    draw();
  }
  function setTransfer(t) { S.transfer = t; $('transfer').value = t; setExposure(S.ev); }
  function setFlicker(on) {
    if (S.flicker) { clearInterval(S.flicker); S.flicker = null; }
    if (on) { if (S.mode !== 'flip') setMode('flip'); S.flicker = setInterval(flip, 500); }
    $('flicker').checked = !!on;
  }

  function wire() {
    $('mode-flip').onclick = function () { setMode('flip'); buttons(); };
    $('mode-side').onclick = function () { setMode('side'); buttons(); };
    $('mode-split').onclick = function () { setMode('split'); buttons(); };
    $('flip').onclick = flip;
    $('flicker').onchange = function () { setFlicker(this.checked); };
    $('fit').onclick = function () { fit(); draw(); };
    $('zoom-in').onclick = function () { var c = centre(); zoomAbout(2, c[0], c[1]); };
    $('zoom-out').onclick = function () { var c = centre(); zoomAbout(0.5, c[0], c[1]); };
    $('one').onclick = function () { var c = centre(); zoomAbout(1 / S.scale, c[0], c[1]); };
    $('grid').onchange = function () { S.grid = this.checked; draw(); };
    $('ev').oninput = function () { setExposure(parseFloat(this.value)); };
    $('ev-reset').onclick = function () { setExposure(D.exposure_ev); };
    $('transfer').onchange = function () { setTransfer(this.value); };
    $('split').oninput = function () { S.split = parseFloat(this.value); draw(); };
    $('next').onclick = function () { jump(1); };
    $('previous').onclick = function () { jump(-1); };
    var sel = $('layer'), shows = $('shows');
    D.layers.forEach(function (L) {
      var o = document.createElement('option');
      o.value = L.name; o.textContent = L.title;
      sel.appendChild(o);
      var b = document.createElement('button');
      b.setAttribute('data-show', L.name); b.textContent = L.name.replace(/_/g, ' '); b.title = L.title + ': ' + L.caption;
      b.onclick = function () { show(L.name); };
      shows.appendChild(b);
    });
    sel.onchange = function () { S.layer = this.value; layout(); draw(); };
    Array.prototype.forEach.call(document.querySelectorAll('[data-show="test"],[data-show="reference"]'), function (b) {
      b.onclick = function () { show(b.getAttribute('data-show')); };
    });
    Array.prototype.forEach.call(document.querySelectorAll('button.copy'), function (b) {
      b.onclick = function () {
        var text = document.getElementById(b.getAttribute('data-for')).textContent;
        var done = function () { b.textContent = 'copied'; setTimeout(function () { b.textContent = 'copy'; }, 1500); };
        if (navigator.clipboard && navigator.clipboard.writeText) navigator.clipboard.writeText(text).then(done, fallback);
        else fallback();
        function fallback() {
          var t = document.createElement('textarea');
          t.value = text; document.body.appendChild(t); t.select();
          try { document.execCommand('copy'); done(); } catch (e) { /* the text stays selectable */ }
          t.remove();
        }
      };
    });
    document.addEventListener('keydown', function (ev) {
      if (ev.target && (ev.target.tagName === 'INPUT' && ev.target.type !== 'range' && ev.target.type !== 'checkbox' || ev.target.tagName === 'SELECT')) return;
      var c = centre(), k = ev.key;
      if (k === 'f' || k === ' ') { flip(); ev.preventDefault(); }
      else if (k === 'a') show('test');
      else if (k === 'b') show('reference');
      else if (k === 'n') jump(1);
      else if (k === 'p') jump(-1);
      else if (k === '+' || k === '=') zoomAbout(2, c[0], c[1]);
      else if (k === '-') zoomAbout(0.5, c[0], c[1]);
      else if (k === '0') { fit(); draw(); }
      else if (k === ']') setExposure(S.ev + 0.5);
      else if (k === '[') setExposure(S.ev - 0.5);
      else if (k === 'g') { S.grid = !S.grid; $('grid').checked = S.grid; draw(); }
      else if (k === 't') setTransfer(S.transfer === 'srgb' ? 'linear' : 'srgb');
      else if (k === '1') { setMode('flip'); buttons(); }
      else if (k === '2') { setMode('side'); buttons(); }
      else if (k === '3') { setMode('split'); buttons(); }
      else return;
    });
    window.addEventListener('resize', function () { setMode(S.mode); });
  }

  // the page's state, for the browser tests and a curious user's console
  window.refshadeViewer = {
    state: S,
    // the 8-bit colour pane `pane` shows at the centre of image pixel (x, y)
    shown: function (pane, x, y) {
      var p = panes[pane], ctx = p.canvas.getContext('2d');
      var d = ctx.getImageData(Math.floor(S.ox + S.scale * (x + 0.5)), Math.floor(S.oy + S.scale * (y + 0.5)), 1, 1).data;
      return [d[0], d[1], d[2]];
    },
    code: code,
    zoomTo: zoomTo,
    jump: jump,
    setExposure: setExposure,
    setTransfer: setTransfer,
    setMode: setMode,
    panes: function () { return panes.map(function (p) { return p.source; }); }
  };

  if (!D.width) { body.setAttribute('data-viewer', 'ready'); return; }
  var work = [plane(D.test), plane(D.reference)].concat(D.layers.map(plane));
  Promise.all(work).then(function (planes) {
    img.test = planes[0]; img.reference = planes[1];
    D.layers.forEach(function (L, i) { lay[L.name] = planes[2 + i]; paintLayer(L); });
    wire();
    $('transfer').value = S.transfer;
    paintImage('test'); paintImage('reference');
    setMode('flip');
    buttons();
    setExposure(S.ev);
    readout();
    // how long the page took to decode and draw its data (ms since navigation)
    body.setAttribute('data-ready-ms', String(Math.round(performance.now())));
    body.setAttribute('data-viewer', 'ready');
  }).catch(function (e) {
    body.setAttribute('data-viewer', 'error: ' + e);
  });
})();
