// One row per fleet drone: its state and numbers, and its commands.
// Each row is <tr data-drone="ID">, its buttons carry data-command.

import { stateOf } from "./model.js";

const COMMANDS = [
  ["takeoff", "Take off"],
  ["land", "Land"],
  ["hover", "Hover"],
  ["emergency", "Emergency"],
];

const COLUMNS = ["state", "converged", "distance", "theta", "battery", "link", "flying", "altitude", "rate"];

const DEG = 180 / Math.PI;

export class DroneTable {
  // onCommand(drone, command) is called by each button
  constructor(tbody, onCommand) {
    this.tbody = tbody;
    this.onCommand = onCommand;
    this.rows = new Map();
  }

  build(drones) {
    this.tbody.replaceChildren();
    this.rows.clear();
    for (const id of drones) {
      const tr = document.createElement("tr");
      tr.dataset.drone = id;
      const name = document.createElement("th");
      name.textContent = id;
      tr.appendChild(name);
      const cells = {};
      for (const column of COLUMNS) {
        const td = document.createElement("td");
        td.dataset.column = column;
        tr.appendChild(td);
        cells[column] = td;
      }
      const controls = document.createElement("td");
      controls.className = "controls";
      for (const [command, label] of COMMANDS) {
        const button = document.createElement("button");
        button.type = "button";
        button.dataset.command = command;
        button.textContent = label;
        if (command === "emergency") button.className = "danger";
        button.addEventListener("click", () => this.onCommand(id, command));
        controls.appendChild(button);
      }
      tr.appendChild(controls);
      this.tbody.appendChild(tr);
      this.rows.set(id, { tr, cells });
    }
  }

  render(model) {
    for (const [id, { tr, cells }] of this.rows) {
      const status = model.statuses.get(id);
      const telemetry = model.telemetry.get(id);
      const pose = model.poses.get(id);
      const state = stateOf(id, model);
      tr.className = `state-${state}`;
      const word = status ? status.state.replace("_", " ") : state;
      cells.state.textContent = status && status.reason ? `${word}: ${status.reason}` : word;
      cells.state.title = cells.state.textContent;
      cells.converged.textContent = status ? (status.converged ? "yes" : "no") : "–";
      cells.distance.textContent = status ? status.distance_m.toFixed(3) : "–";
      cells.theta.textContent = status ? (status.theta * DEG).toFixed(1) : "–";
      cells.battery.textContent = telemetry ? `${telemetry.battery_pct}%` : "–";
      cells.battery.classList.toggle("warn", !!telemetry && telemetry.low_battery);
      cells.link.textContent = telemetry ? telemetry.link : "none";
      cells.flying.textContent = telemetry ? (telemetry.flying ? "yes" : "no") : "–";
      cells.altitude.textContent = pose ? pose.position[2].toFixed(2) : "–";
      const rate = model.rates[id];
      cells.rate.textContent = rate === undefined ? "–" : rate.toFixed(0);
    }
  }
}

// Ask before something that cannot be undone; resolves true when confirmed.
export function confirmAction(text) {
  const dialog = document.getElementById("confirm");
  document.getElementById("confirm-text").textContent = text;
  return new Promise((resolve) => {
    dialog.addEventListener("close", () => resolve(dialog.returnValue === "ok"), { once: true });
    dialog.returnValue = "";
    dialog.showModal();
  });
}
