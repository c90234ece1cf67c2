// The arena from above, in metres: grid and scale, pan (drag) and zoom (wheel),
// every body with its heading, segment, altitude and trail, each slave's goal
// (ghosted) with a line to its master, and the four-point formation shape.
//
// SVG user units are metres with y flipped (svg y = -world y), so that the
// view is world x to the right and world y up. Each body's <g> carries
// data-body, data-x, data-y, data-z (m, world) and data-yaw (rad) of the pose
// it shows.

import { stateOf } from "./model.js";

const SVG = "http://www.w3.org/2000/svg";
const STEPS = [0.1, 0.2, 0.25, 0.5, 1, 2, 2.5, 5, 10, 20, 50];
const TRAIL_S = 4;

function el(name, attrs = {}, parent = null) {
  const node = document.createElementNS(SVG, name);
  for (const [k, v] of Object.entries(attrs)) node.setAttribute(k, v);
  if (parent) parent.appendChild(node);
  return node;
}

const f3 = (v) => v.toFixed(3);
const pt = (p) => `${f3(p[0])},${f3(-p[1])}`;

export class ArenaMap {
  constructor(svg) {
    this.svg = svg;
    this.layers = Object.fromEntries(
      ["grid", "shapes", "trails", "goals", "preview", "bodies"].map((id) => [id, svg.querySelector(`#${id}`)]),
    );
    this.view = { cx: 0, cy: 2, width: 10 }; // metres
    this.userMoved = false;
    this.bodies = new Map(); // id -> {g, heading, segment, label}
    this.trails = new Map(); // id -> {line, points: [{t, x, y}]}
    this.gridKey = "";
    this.listen();
  }

  // metres per screen pixel
  get mpp() {
    return this.view.width / Math.max(this.svg.clientWidth, 1);
  }

  viewBox() {
    const w = this.view.width;
    const h = w * (this.svg.clientHeight / Math.max(this.svg.clientWidth, 1));
    return { x: this.view.cx - w / 2, y: -this.view.cy - h / 2, w, h };
  }

  listen() {
    let drag = null;
    this.svg.addEventListener("pointerdown", (e) => {
      drag = { x: e.clientX, y: e.clientY, cx: this.view.cx, cy: this.view.cy };
      this.svg.setPointerCapture(e.pointerId);
    });
    this.svg.addEventListener("pointermove", (e) => {
      if (!drag) return;
      this.view.cx = drag.cx - (e.clientX - drag.x) * this.mpp;
      this.view.cy = drag.cy + (e.clientY - drag.y) * this.mpp;
      this.userMoved = true;
      this.applyView();
    });
    this.svg.addEventListener("pointerup", () => (drag = null));
    this.svg.addEventListener(
      "wheel",
      (e) => {
        e.preventDefault();
        const rect = this.svg.getBoundingClientRect();
        const box = this.viewBox();
        const wx = box.x + ((e.clientX - rect.left) / rect.width) * box.w;
        const wy = -(box.y + ((e.clientY - rect.top) / rect.height) * box.h);
        const k = Math.exp(e.deltaY * 0.001);
        this.view.width = Math.min(Math.max(this.view.width * k, 0.5), 200);
        this.view.cx = wx + (this.view.cx - wx) * k;
        this.view.cy = wy + (this.view.cy - wy) * k;
        this.userMoved = true;
        this.applyView();
      },
      { passive: false },
    );
    window.addEventListener("resize", () => this.applyView());
  }

  // Fit every body and goal in view, with a margin.
  fit(model) {
    const xs = [];
    const ys = [];
    for (const pose of model.poses.values()) {
      xs.push(pose.position[0]);
      ys.push(pose.position[1]);
    }
    for (const goal of model.goals) {
      for (const p of goal.segment) {
        xs.push(p[0]);
        ys.push(p[1]);
      }
    }
    if (!xs.length) return;
    const [x0, x1, y0, y1] = [Math.min(...xs), Math.max(...xs), Math.min(...ys), Math.max(...ys)];
    const aspect = this.svg.clientHeight / Math.max(this.svg.clientWidth, 1) || 1;
    this.view.cx = (x0 + x1) / 2;
    this.view.cy = (y0 + y1) / 2;
    this.view.width = Math.max(x1 - x0 + 2, (y1 - y0 + 2) / aspect, 3);
    this.applyView();
  }

  applyView() {
    const b = this.viewBox();
    this.svg.setAttribute("viewBox", `${b.x} ${b.y} ${b.w} ${b.h}`);
    this.svg.style.setProperty("--px", `${this.mpp}`);
    this.drawGrid(b);
    this.drawScale();
  }

  step() {
    const wanted = this.view.width / 10;
    return STEPS.find((s) => s >= wanted) ?? STEPS[STEPS.length - 1];
  }

  drawGrid(b) {
    const step = this.step();
    const key = `${b.x.toFixed(2)} ${b.y.toFixed(2)} ${b.w.toFixed(2)} ${b.h.toFixed(2)}`;
    if (key === this.gridKey) return;
    this.gridKey = key;
    const g = this.layers.grid;
    g.replaceChildren();
    const font = 11 * this.mpp;
    for (let x = Math.ceil(b.x / step) * step; x <= b.x + b.w; x += step) {
      el("line", { x1: x, x2: x, y1: b.y, y2: b.y + b.h, class: Math.abs(x) < 1e-9 ? "axis" : "" }, g);
      el("text", { x: x + 2 * this.mpp, y: b.y + b.h - 4 * this.mpp, "font-size": font }, g).textContent =
        `${+x.toFixed(2)}`;
    }
    for (let y = Math.ceil(b.y / step) * step; y <= b.y + b.h; y += step) {
      el("line", { x1: b.x, x2: b.x + b.w, y1: y, y2: y, class: Math.abs(y) < 1e-9 ? "axis" : "" }, g);
      el("text", { x: b.x + 3 * this.mpp, y: y - 2 * this.mpp, "font-size": font }, g).textContent =
        `${+(-y).toFixed(2)}`;
    }
  }

  drawScale() {
    const step = this.step();
    document.getElementById("scale-bar").style.width = `${step / this.mpp}px`;
    document.getElementById("scale-label").textContent = `${step} m`;
  }

  render(model, now) {
    if (!this.userMoved && model.poses.size && !this.fitted) {
      this.fitted = true;
      this.fit(model);
    }
    if (!this.svg.getAttribute("viewBox")) this.applyView();
    this.drawGoals(this.layers.goals, model.goals, model, "goal");
    this.drawGoals(this.layers.preview, model.preview ?? [], model, "preview");
    this.drawShapes(model.goals);
    this.drawTrails(model, now);
    this.drawBodies(model);
  }

  drawShapes(goals) {
    const g = this.layers.shapes;
    g.replaceChildren();
    for (const goal of goals) {
      const [o, p] = goal.master_segment;
      const [p1, p2] = goal.segment;
      el("polygon", { points: [o, p, p2, p1].map(pt).join(" "), class: "shape", "data-shape": goal.drone }, g);
    }
  }

  drawGoals(layer, goals, model, kind) {
    layer.replaceChildren();
    const r = 5 * this.mpp;
    for (const goal of goals) {
      const [p1, p2] = goal.segment;
      const g = el("g", { class: kind, "data-goal": goal.drone }, layer);
      el("line", { x1: p1[0], y1: -p1[1], x2: p2[0], y2: -p2[1], class: "goal-segment" }, g);
      el("circle", { cx: p1[0], cy: -p1[1], r: r * 0.8 }, g);
      el("circle", { cx: p2[0], cy: -p2[1], r }, g);
      const slave = model.poses.get(goal.drone);
      const master = model.poses.get(goal.master);
      if (slave && master && kind === "goal") {
        el(
          "line",
          {
            x1: slave.position[0],
            y1: -slave.position[1],
            x2: master.position[0],
            y2: -master.position[1],
            class: "to-master",
          },
          g,
        );
      }
    }
  }

  drawTrails(model, now) {
    for (const [id, pose] of model.poses) {
      let trail = this.trails.get(id);
      if (!trail) {
        trail = { line: el("polyline", { class: "trail", "data-trail": id }, this.layers.trails), points: [] };
        this.trails.set(id, trail);
      }
      const last = trail.points[trail.points.length - 1];
      const [x, y] = pose.position;
      if (pose.tracked && (!last || now - last.t > 50)) trail.points.push({ t: now, x, y });
      while (trail.points.length && now - trail.points[0].t > TRAIL_S * 1000) trail.points.shift();
      trail.line.setAttribute("points", trail.points.map((q) => `${f3(q.x)},${f3(-q.y)}`).join(" "));
      trail.line.setAttribute("class", `trail state-${stateOf(id, model)}`);
    }
  }

  body(id) {
    let b = this.bodies.get(id);
    if (b) return b;
    const g = el("g", { class: "body", "data-body": id }, this.layers.bodies);
    b = {
      g,
      segment: el("line", { class: "segment" }, g),
      first: el("circle", { class: "first" }, g),
      heading: el("path", { class: "heading" }, g),
      label: el("text", { class: "label" }, g),
    };
    this.bodies.set(id, b);
    return b;
  }

  drawBodies(model) {
    const s = this.mpp;
    for (const [id, pose] of model.poses) {
      const b = this.body(id);
      const [x, y, z] = pose.position;
      const yaw = pose.yaw;
      b.g.dataset.x = `${x}`;
      b.g.dataset.y = `${y}`;
      b.g.dataset.z = `${z}`;
      b.g.dataset.yaw = `${yaw}`;
      b.g.dataset.frameSeq = `${pose.frame_seq}`;
      b.g.dataset.tracked = `${pose.tracked}`;
      b.g.setAttribute("class", `body state-${stateOf(id, model)}`);
      const [q1, q2] = pose.segment;
      b.segment.setAttribute("x1", f3(q1[0]));
      b.segment.setAttribute("y1", f3(-q1[1]));
      b.segment.setAttribute("x2", f3(q2[0]));
      b.segment.setAttribute("y2", f3(-q2[1]));
      b.first.setAttribute("cx", f3(q1[0]));
      b.first.setAttribute("cy", f3(-q1[1]));
      b.first.setAttribute("r", f3(3 * s));
      // a dart pointing along the body's x axis, 22 px long
      const L = 22 * s;
      const W = 8 * s;
      const c = Math.cos(yaw);
      const n = Math.sin(yaw);
      const tip = [x + L * 0.6 * c, y + L * 0.6 * n];
      const left = [x - L * 0.4 * c - W * n, y - L * 0.4 * n + W * c];
      const right = [x - L * 0.4 * c + W * n, y - L * 0.4 * n - W * c];
      b.heading.setAttribute("d", `M${pt(tip)} L${pt(left)} L${pt([x, y])} L${pt(right)} Z`);
      b.label.setAttribute("x", f3(x + 12 * s));
      b.label.setAttribute("y", f3(-y - 10 * s));
      b.label.setAttribute("font-size", f3(12 * s));
      b.label.setAttribute("stroke-width", f3(3 * s));
      b.label.textContent = `${id} ${z.toFixed(2)} m`;
    }
  }
}
