// The formation editor: one slave's master, shape, side and lengths.
//
// "Preview" asks the API for a dry run and draws the goals it would give;
// "Apply" sets it. Each validation message the API returns (its loc names a
// field) is shown next to that field; any other beside the buttons.

import { ApiError, describe } from "./api.js";

const NUMBERS = ["distance_m", "master_span_m", "slave_span_m", "altitude_offset_m"];

export class FormationEditor {
  // api(method, path, body) makes a change; onPreview(goals|null) draws a preview
  constructor(form, api, onPreview) {
    this.form = form;
    this.api = api;
    this.onPreview = onPreview;
    this.model = null;
    for (const field of form.querySelectorAll("[name]")) {
      const error = document.createElement("span");
      error.className = "field-error";
      error.dataset.errorFor = field.name;
      field.closest("label").appendChild(error);
    }
    this.result = form.querySelector("#editor-result");
    form.elements.drone.addEventListener("change", () => this.fillFor(form.elements.drone.value));
    form.elements.master.addEventListener("change", () => this.fillLengths());
    form.elements.shape.addEventListener("change", () => this.fillLengths());
    form.querySelector("#preview-button").addEventListener("click", () => this.preview());
    form.addEventListener("submit", (e) => {
      e.preventDefault();
      this.apply();
    });
    form.querySelector("#clear-button").addEventListener("click", () => this.clear());
  }

  field(name) {
    return this.form.elements[name];
  }

  bodySpan(id) {
    const fleet = this.model.fleet;
    const body = [...fleet.drones, ...fleet.bodies].find((b) => b.id === id);
    return body ? body.marker_span_m : 0.5;
  }

  // The slave and master choices, from the fleet file.
  build(model) {
    this.model = model;
    const { drones, bodies } = model.fleet;
    const slave = this.field("drone");
    const keep = slave.value;
    this.masters = [...bodies.map((b) => b.id), ...drones.map((d) => d.id)];
    slave.replaceChildren(...drones.map((d) => new Option(d.id, d.id)));
    if (keep) slave.value = keep;
    this.fillFor(slave.value);
  }

  // The form for ``drone``: its assignment, or the fleet file's defaults.
  fillFor(drone) {
    const master = this.field("master");
    const choices = this.masters.filter((id) => id !== drone);
    master.replaceChildren(...choices.map((id) => new Option(id, id)));
    const current = this.model.assignments[drone];
    this.clearErrors();
    if (current) {
      const spec = current.spec;
      for (const name of ["master", "shape", "side", ...NUMBERS]) this.field(name).value = spec[name];
      return;
    }
    this.field("shape").value = "square";
    this.field("side").value = "left";
    this.field("altitude_offset_m").value = 0;
    this.fillLengths();
  }

  // Lp from the master's marker span; L = Lp; Lq = Lp but for a trapezoid, the slave's span.
  fillLengths() {
    const lp = this.bodySpan(this.field("master").value);
    let lq = lp;
    if (this.field("shape").value === "trapezoid") {
      const own = this.bodySpan(this.field("drone").value);
      lq = Math.abs(own - lp) > 1e-6 ? own : lp * 0.6;
    }
    this.field("master_span_m").value = lp;
    this.field("distance_m").value = lp;
    this.field("slave_span_m").value = lq;
  }

  spec() {
    const control = this.model.fleet.control;
    const spec = {
      master: this.field("master").value,
      shape: this.field("shape").value,
      side: this.field("side").value,
      position_tolerance_m: control.position_tolerance_m,
      yaw_tolerance_deg: control.yaw_tolerance_deg,
    };
    for (const name of NUMBERS) {
      const text = this.field(name).value.trim();
      // an empty or unreadable number goes as text, for the API to name its field
      spec[name] = text === "" ? null : Number.isFinite(Number(text)) ? Number(text) : text;
    }
    return spec;
  }

  clearErrors() {
    for (const span of this.form.querySelectorAll("[data-error-for]")) span.textContent = "";
    this.form.querySelector("[data-errors-for='*']").textContent = "";
    this.result.textContent = "";
  }

  showErrors(err) {
    const other = [];
    const detail = err instanceof ApiError ? err.detail : [{ loc: [], msg: String(err) }];
    for (const item of detail) {
      const name = [...item.loc].reverse().find((part) => typeof part === "string" && this.form.elements[part]);
      const span = name && this.form.querySelector(`[data-error-for="${name}"]`);
      if (span) span.textContent = span.textContent ? `${span.textContent}; ${item.msg}` : item.msg;
      else other.push(item.msg);
    }
    const status = err instanceof ApiError ? `${err.status}: ` : "";
    this.form.querySelector("[data-errors-for='*']").textContent = other.length
      ? `${status}${other.join("; ")}`
      : `${status}see the fields above`;
  }

  async preview() {
    this.clearErrors();
    const drone = this.field("drone").value;
    try {
      const plan = await this.api("PUT", `/api/v1/formations/${drone}?dry_run=true`, this.spec());
      // only the goals the change moves: the others stay as they are
      const changed = new Set(plan.changes.filter((c) => c.action === "set").map((c) => c.drone));
      this.onPreview(plan.goals.filter((g) => changed.has(g.drone)));
      const warnings = plan.warnings.map((w) => w.msg).join("; ");
      this.result.textContent = `dry run: ${drone} would follow ${this.spec().master}; goals previewed on the map${warnings ? ` (${warnings})` : ""}`;
    } catch (err) {
      this.onPreview(null);
      this.showErrors(err);
    }
  }

  async apply() {
    this.clearErrors();
    const drone = this.field("drone").value;
    try {
      const stored = await this.api("PUT", `/api/v1/formations/${drone}`, this.spec());
      this.model.assignments[drone] = stored;
      this.onPreview(null);
      this.result.textContent = `${drone} follows ${stored.spec.master} (revision ${stored.revision})`;
    } catch (err) {
      this.showErrors(err);
    }
  }

  async clear() {
    this.clearErrors();
    const drone = this.field("drone").value;
    try {
      await this.api("DELETE", `/api/v1/formations/${drone}`);
      delete this.model.assignments[drone];
      this.onPreview(null);
      this.result.textContent = `${drone}: formation cleared (it hovers)`;
    } catch (err) {
      this.result.textContent = describe(err);
    }
  }
}
