// The live page of a gcs-swarm `fly` run: draws the server's scene / coverage / state
// messages (gcs_swarm/web/state.py) on a Leaflet map and sends the operator's commands.
// Positions arrive in the mission frame (x east, y north, m). A geodetic mission is drawn on
// Web Mercator about its origin (a local tangent plane: lat = lat0 + y / M, lon = lon0 +
// x / (N cos lat0), M and N the WGS-84 radii of curvature there; off by |p|^2 tan(lat0) / R,
// about 2 mm at 100 m), a local one in metres (CRS.Simple). Everything the page shows is on
// window.gcsSwarm, for people debugging and for the browser tests.
"use strict";

(function () {
  const STATUS_COLOURS = {
    waiting: "#9e9e9e", starting: "#1e88e5", flying: "#2e7d32", returning: "#ef6c00",
    landed: "#616161", out: "#c62828", lost: "#b71c1c",
  };
  const TRAIL_COLOURS = ["#1b5e20", "#4a148c", "#0d47a1", "#e65100", "#880e4f", "#006064",
    "#3e2723", "#33691e"];
  const WGS84_A = 6378137.0, WGS84_E2 = 6.69437999014e-3;
  const DEG = 180 / Math.PI;

  const page = window.gcsSwarm = {
    scene: null, state: null, coverage: null, coveredCells: 0, connected: false,
    replies: [], errors: [], markers: {}, frame: null,
    /** mission-frame metres -> [lat, lng] of the map */
    toLatLng: null,
    /** [lat, lng] of the map -> mission-frame [x, y] metres */
    toMetres: null,
    markerLatLng(id) {
      const m = page.markers[id];
      if (!m) return null;
      const ll = m.getLatLng();
      return [ll.lat, ll.lng];
    },
  };
  window.addEventListener("error", (ev) => page.errors.push(String(ev.message)));

  let map = null;
  const layers = {};
  let lastEvents = -1;
  let nextCommandId = 1;
  let finished = false;

  // ---- the map's projection ----------------------------------------------------------------

  function setProjection(scene) {
    if (scene.frame === "geodetic" && scene.origin) {
      const lat0 = scene.origin.lat_deg / DEG, lon0 = scene.origin.lon_deg / DEG;
      const s = Math.sin(lat0), w = Math.sqrt(1 - WGS84_E2 * s * s);
      const m = WGS84_A * (1 - WGS84_E2) / (w * w * w), n = WGS84_A / w;
      const c = Math.cos(lat0);
      page.toLatLng = (x, y) => [(lat0 + y / m) * DEG, (lon0 + x / (n * c)) * DEG];
      page.toMetres = (lat, lng) => [(lng / DEG - lon0) * n * c, (lat / DEG - lat0) * m];
      page.frame = "geodetic";
    } else {
      page.toLatLng = (x, y) => [y, x];
      page.toMetres = (lat, lng) => [lng, lat];
      page.frame = "local";
    }
  }

  const ll = (p) => page.toLatLng(p[0], p[1]);
  const lls = (pts) => pts.map(ll);

  function makeMap(scene) {
    const el = document.getElementById("map");
    const geodetic = page.frame === "geodetic";
    el.classList.toggle("local", !geodetic);
    map = L.map(el, geodetic
      ? { zoomSnap: 0.25, maxZoom: 24 }
      : { crs: L.CRS.Simple, zoomSnap: 0.25, minZoom: -6, maxZoom: 8 });
    L.control.scale({ metric: true, imperial: false, maxWidth: 160 }).addTo(map);
    const b = scene.bounds_m;
    map.fitBounds(L.latLngBounds([ll([b[0], b[1]]), ll([b[2], b[3]])]).pad(0.15));
    for (const name of ["grid", "static", "coverage", "cells", "region", "trails", "vehicles"]) {
      layers[name] = L.layerGroup().addTo(map);
    }
    if (geodetic) {
      map.on("moveend", drawGraticule);
      drawGraticule();
    }
  }

  function setTiles(scene) {
    if (layers.tiles) {
      layers.tiles.remove();
      layers.tiles = null;
    }
    if (page.frame === "geodetic" && scene.tiles) {
      layers.tiles = L.tileLayer(scene.tiles.url, {
        attribution: scene.tiles.attribution, maxNativeZoom: 19, maxZoom: 24,
      }).addTo(map);
      layers.tiles.bringToBack();
    }
  }

  // lat/lon lines at a round step, labelled at the map's left and top edges
  function drawGraticule() {
    const g = layers.grid;
    g.clearLayers();
    const b = map.getBounds();
    const span = Math.max(b.getNorth() - b.getSouth(), b.getEast() - b.getWest());
    const steps = [1e-5, 2e-5, 5e-5, 1e-4, 2e-4, 5e-4, 1e-3, 2e-3, 5e-3, 1e-2, 2e-2, 5e-2, 0.1];
    const step = steps.find((s) => span / s <= 8) || 0.5;
    const digits = Math.max(0, Math.ceil(-Math.log10(step)));
    const style = { color: "#78909c", weight: 0.6, opacity: 0.7, interactive: false };
    const label = (text, at) => L.marker(at, {
      interactive: false, keyboard: false,
      icon: L.divIcon({ className: "grid-label", html: text, iconSize: null }),
    }).addTo(g);
    for (let lat = Math.ceil(b.getSouth() / step) * step; lat < b.getNorth(); lat += step) {
      L.polyline([[lat, b.getWest()], [lat, b.getEast()]], style).addTo(g);
      label(`${lat.toFixed(digits)}°`, [lat, b.getWest()]);
    }
    for (let lng = Math.ceil(b.getWest() / step) * step; lng < b.getEast(); lng += step) {
      L.polyline([[b.getSouth(), lng], [b.getNorth(), lng]], style).addTo(g);
      label(`${lng.toFixed(digits)}°`, [b.getNorth(), lng]);
    }
  }

  // ---- messages ----------------------------------------------------------------------------

  function onScene(scene) {
    const first = page.scene === null;
    page.scene = scene;
    if (first) {
      setProjection(scene);
      makeMap(scene);
      document.getElementById("mission").textContent = scene.mission;
      document.title = `gcs-swarm: ${scene.mission}`;
    }
    setTiles(scene);
    const s = layers.static;
    s.clearLayers();
    if (scene.field_m) {
      L.polygon(lls(scene.field_m), { color: "#5d4037", weight: 2, fill: false }).addTo(s);
    }
    for (const zone of scene.exclusions_m) {
      L.polygon(lls(zone), { color: "#c62828", weight: 1.5, fillOpacity: 0.2, dashArray: "4 3" })
        .addTo(s);
    }
    for (const ob of scene.obstacles) {
      if (ob.outline_m.length === 1) {
        L.circle(ll(ob.outline_m[0]), { radius: ob.inflate_m, color: "#6d4c41", weight: 1 })
          .addTo(s);
      } else {
        L.polygon(lls(ob.outline_m), { color: "#6d4c41", weight: 1 }).addTo(s);
      }
    }
    L.polyline(lls(scene.path_m), { color: "#1565c0", weight: 2, dashArray: "6 6", opacity: 0.8 })
      .addTo(s);
    if (page.coverage) drawCoverage(page.coverage);
  }

  function onCoverage(msg) {
    page.coverage = msg;
    if (page.scene) drawCoverage(msg);
  }

  function drawCoverage(msg) {
    const grid = page.scene.coverage_grid;
    if (!grid) return;
    const bytes = Uint8Array.from(atob(msg.bits), (c) => c.charCodeAt(0));
    const canvas = document.createElement("canvas");
    canvas.width = grid.nx;
    canvas.height = grid.ny;
    const ctx = canvas.getContext("2d");
    const img = ctx.createImageData(grid.nx, grid.ny);
    let count = 0;
    for (let j = 0; j < grid.ny; j++) {
      const row = (grid.ny - 1 - j) * grid.nx; // canvas row 0 is the north edge
      for (let i = 0; i < grid.nx; i++) {
        const k = j * grid.nx + i;
        if ((bytes[k >> 3] >> (7 - (k & 7))) & 1) {
          const o = (row + i) * 4;
          img.data[o] = 67; img.data[o + 1] = 160; img.data[o + 2] = 71; img.data[o + 3] = 140;
          count++;
        }
      }
    }
    ctx.putImageData(img, 0, 0);
    page.coveredCells = count;
    page.coveredAreaDrawnM2 = count * grid.cell_m * grid.cell_m;
    const [x0, y0] = grid.origin_m;
    const bounds = [ll([x0, y0]), ll([x0 + grid.nx * grid.cell_m, y0 + grid.ny * grid.cell_m])];
    layers.coverage.clearLayers();
    L.imageOverlay(canvas.toDataURL(), bounds, { className: "coverage", interactive: false })
      .addTo(layers.coverage);
  }

  function vehicleIcon(v) {
    const colour = STATUS_COLOURS[v.status] || "#9e9e9e";
    const turn = v.heading_deg === null ? 0 : v.heading_deg;
    const nose = v.heading_deg === null
      ? '<circle r="7" cx="0" cy="0"/>'
      : '<path d="M0,-11 L7,8 L0,4 L-7,8 Z"/>';
    return L.divIcon({
      className: "vehicle-icon", iconSize: [24, 24], iconAnchor: [12, 12],
      html: `<svg width="24" height="24" viewBox="-12 -12 24 24"><g transform="rotate(${turn})"`
        + ` fill="${colour}" stroke="#fff" stroke-width="1.5">${nose}</g>`
        + `<text y="4" x="9" font-size="10" fill="#000">${v.sys_id}</text></svg>`,
    });
  }

  function onState(st) {
    page.state = st;
    if (!page.scene) return;
    finished = st.finished;
    header(st);
    // F(t) and the latest tick's cells and centroids
    layers.region.clearLayers();
    L.polygon(lls(st.region_m), { color: "#1565c0", weight: 2, fillOpacity: 0.08 })
      .addTo(layers.region);
    layers.cells.clearLayers();
    for (const c of st.cells) {
      if (c.cell_m.length >= 3) {
        L.polygon(lls(c.cell_m), { color: "#546e7a", weight: 1, fill: false, interactive: false })
          .addTo(layers.cells);
      }
      L.circleMarker(ll(c.centroid_m), { radius: 3, color: "#37474f", weight: 1,
        fillColor: "#fff", fillOpacity: 1, interactive: false }).addTo(layers.cells);
    }
    // vehicles and trails
    layers.trails.clearLayers();
    const seen = new Set();
    st.vehicles.forEach((v, k) => {
      if (v.trail_m.length >= 2) {
        L.polyline(lls(v.trail_m), { color: TRAIL_COLOURS[k % TRAIL_COLOURS.length], weight: 2,
          opacity: 0.6, interactive: false }).addTo(layers.trails);
      }
      if (!v.pos_enu_m) return;
      seen.add(String(v.sys_id));
      const at = ll(v.pos_enu_m);
      let m = page.markers[v.sys_id];
      if (!m) {
        m = page.markers[v.sys_id] = L.marker(at, { icon: vehicleIcon(v), title: `vehicle ${v.sys_id}` })
          .addTo(layers.vehicles);
      } else {
        m.setLatLng(at);
      }
      const key = `${v.status}|${v.heading_deg === null ? "-" : Math.round(v.heading_deg)}`;
      if (m.iconKey !== key) {
        m.setIcon(vehicleIcon(v));
        m.iconKey = key;
      }
    });
    for (const id of Object.keys(page.markers)) {
      if (!seen.has(id)) {
        page.markers[id].remove();
        delete page.markers[id];
      }
    }
    sidePanel(st);
    if (st.events_total !== lastEvents) eventLog(st);
  }

  const yesNo = (v, yes, no) => (v === null || v === undefined ? "-" : v ? yes : no);
  const fmt = (v, digits, unit) => (v === null || v === undefined ? "-" : `${v.toFixed(digits)}${unit}`);

  function header(st) {
    document.getElementById("phase").textContent = st.phase;
    document.getElementById("bar").classList.toggle("paused", st.paused);
    document.getElementById("clock").textContent = `mission ${st.t_s.toFixed(1)} s`;
    document.getElementById("progress").value = st.progress;
    document.getElementById("task").textContent =
      `task ${st.task_s.toFixed(1)} / ${fmt(st.task_length_s, 0, "")} s`;
    document.getElementById("covered").textContent = st.coverage
      ? `covered ${(100 * st.coverage.fraction).toFixed(1)} % (${st.coverage.covered_m2.toFixed(0)} m²)`
      : "covered -";
  }

  function sidePanel(st) {
    const box = document.getElementById("vehicles");
    for (const v of st.vehicles) {
      let card = document.getElementById(`vehicle-${v.sys_id}`);
      if (!card) {
        card = document.createElement("div");
        card.className = "vehicle";
        card.id = `vehicle-${v.sys_id}`;
        card.innerHTML = `<h3><span>vehicle ${v.sys_id}</span><span class="status"></span></h3>`
          + '<table><tbody></tbody></table><div class="warning"></div>'
          + `<div class="actions"><button id="land-${v.sys_id}" data-command="land"`
          + ` data-sys-id="${v.sys_id}">Land vehicle ${v.sys_id}</button>`
          + `<button id="rtl-${v.sys_id}" data-command="rtl" data-sys-id="${v.sys_id}">`
          + `Return vehicle ${v.sys_id}</button></div>`;
        box.appendChild(card);
      }
      card.style.borderLeftColor = STATUS_COLOURS[v.status] || "#999";
      card.querySelector(".status").textContent = v.status;
      const rows = [
        ["mode", v.mode || "-", "armed", yesNo(v.armed, "yes", "no")],
        ["altitude", fmt(v.alt_m, 1, " m"), "speed", fmt(v.speed_m_s, 1, " m/s")],
        ["battery", fmt(v.battery_pct, 0, " %"), "GPS", yesNo(v.gps_ok, "ok", "no fix")],
        ["link age", fmt(v.link_age_s, 1, " s"),
          "loss", v.loss_fraction === null ? "-" : `${(100 * v.loss_fraction).toFixed(1)} %`],
      ];
      card.querySelector("tbody").innerHTML = rows.map(
        (r) => `<tr>${r.map((c) => `<td>${escapeHtml(String(c))}</td>`).join("")}</tr>`).join("");
      card.querySelector(".warning").textContent = v.warning || "";
    }
  }

  function eventLog(st) {
    lastEvents = st.events_total;
    const ol = document.getElementById("log");
    ol.innerHTML = st.events.slice().reverse().map(
      (e) => `<li class="${e.level}">${e.t_s.toFixed(1)} s ${escapeHtml(e.text)}</li>`).join("");
  }

  function escapeHtml(text) {
    return text.replace(/[&<>"']/g, (c) => ({
      "&": "&amp;", "<": "&lt;", ">": "&gt;", '"': "&quot;", "'": "&#39;" }[c]));
  }

  // ---- commands ----------------------------------------------------------------------------

  const DESCRIPTIONS = {
    pause: () => "pause the task (F(t) holds)", resume: () => "resume the task",
    land: (id) => `land vehicle ${id}`, rtl: (id) => `send vehicle ${id} home`,
    "land-all": () => "land every vehicle (ends the mission)",
    abort: () => "abort the mission (its end action for every vehicle)",
  };
  let socket = null;
  let pending = null; // the command waiting for its confirmation

  document.addEventListener("click", (ev) => {
    const button = ev.target.closest("button[data-command]");
    if (!button) return;
    const name = button.dataset.command;
    const sysId = button.dataset.sysId ? Number(button.dataset.sysId) : null;
    pending = { type: "command", name, sys_id: sysId };
    const text = DESCRIPTIONS[name](sysId);
    document.getElementById("confirm-text").textContent = `${text[0].toUpperCase()}${text.slice(1)}?`;
    const dialog = document.getElementById("confirm");
    dialog.returnValue = ""; // Esc closes it without a value: a cancel
    dialog.showModal();
  });
  document.getElementById("confirm").addEventListener("close", () => {
    const dialog = document.getElementById("confirm");
    const cmd = pending;
    pending = null;
    if (dialog.returnValue !== "yes" || cmd === null) {
      if (cmd) showReply({ accepted: null, text: `cancelled: ${DESCRIPTIONS[cmd.name](cmd.sys_id)}` });
      return;
    }
    cmd.id = nextCommandId++;
    if (!socket || socket.readyState !== WebSocket.OPEN) {
      showReply({ accepted: false, text: "not sent: no connection to fly" });
      return;
    }
    socket.send(JSON.stringify(cmd));
    showReply({ accepted: null, text: `sent: ${DESCRIPTIONS[cmd.name](cmd.sys_id)}…` });
  });

  function showReply(msg) {
    const el = document.getElementById("reply");
    el.textContent = msg.text;
    el.className = `reply${msg.accepted === true ? " accepted" : msg.accepted === false ? " refused" : ""}`;
  }

  function onReply(msg) {
    page.replies.push(msg);
    showReply(msg);
  }

  // ---- the connection ----------------------------------------------------------------------

  const handlers = { scene: onScene, coverage: onCoverage, state: onState, reply: onReply };

  function connect() {
    const proto = location.protocol === "https:" ? "wss:" : "ws:";
    socket = new WebSocket(`${proto}//${location.host}/ws`);
    socket.onopen = () => { page.connected = true; };
    socket.onmessage = (ev) => {
      const msg = JSON.parse(ev.data);
      const handle = handlers[msg.type];
      if (handle) handle(msg);
    };
    socket.onclose = () => {
      page.connected = false;
      if (finished) {
        showReply({ accepted: null, text: "the run is over: fly has stopped serving" });
      } else {
        setTimeout(connect, 1000); // fly still runs: the connection comes back
      }
    };
  }
  connect();
})();
