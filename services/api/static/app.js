// The live page: the fleet from /api/v1/fleet, then the stream, drawn at most
// once an animation frame.

import { change, describe, request } from "./api.js";
import { FormationEditor } from "./editor.js";
import { ArenaMap } from "./map.js";
import { applyFrame, newModel } from "./model.js";
import { connectStream } from "./stream.js";
import { DroneTable, confirmAction } from "./table.js";

const model = newModel();
const map = new ArenaMap(document.getElementById("map"));
const notice = document.getElementById("notice");
let dirty = true;

function say(text, kind = "error") {
  notice.textContent = text;
  notice.className = `notice ${kind}`;
  notice.hidden = !text;
}

const api = (method, path, body) => change(method, path, body, model.fleet?.token_required);

async function command(drone, mode) {
  if (mode === "emergency") {
    const ok = await confirmAction(`Emergency: cut the motors of ${drone} now? It falls where it is.`);
    if (!ok) return;
  }
  try {
    const done = await api("POST", `/api/v1/drones/${drone}/${mode}`);
    say(`${drone}: ${mode} sent (seq ${done.sent[0].seq})`, "ok");
  } catch (err) {
    say(`${drone}: ${mode} not sent. ${describe(err)}`);
  }
}

async function fleetCommand(mode) {
  if (mode === "emergency") {
    const ok = await confirmAction("Emergency stop all: cut the motors of every drone now? They fall where they are.");
    if (!ok) return;
  }
  try {
    const done = await api("POST", `/api/v1/fleet/${mode}`);
    const sent = done.sent.map((c) => c.drone).join(", ");
    const refused = done.not_sent.map((e) => e.msg).join("; ");
    say(`${mode} sent to ${sent}${refused ? `. Not sent: ${refused}` : ""}`, refused ? "error" : "ok");
  } catch (err) {
    say(`${mode} not sent. ${describe(err)}`);
  }
}

const table = new DroneTable(document.querySelector("#drones tbody"), command);
const editor = new FormationEditor(document.getElementById("editor"), api, (goals) => {
  model.preview = goals;
  dirty = true;
});

document.getElementById("land-all").addEventListener("click", () => fleetCommand("land"));
document.getElementById("emergency-all").addEventListener("click", () => fleetCommand("emergency"));
document.getElementById("fit").addEventListener("click", () => map.fit(model));

// The fleet file and the assignments; asked again after every reconnection,
// since the API may have restarted with another fleet.
async function loadFleet() {
  try {
    const [fleet, graph] = await Promise.all([request("GET", "/api/v1/fleet"), request("GET", "/api/v1/formations")]);
    const first = model.fleet === null;
    model.fleet = fleet;
    model.drones = new Set(fleet.drones.map((d) => d.id));
    model.assignments = graph.assignments;
    document.getElementById("zenoh-state").textContent = fleet.zenoh_ready ? "zenoh up" : "zenoh down";
    if (first) {
      table.build(fleet.drones.map((d) => d.id));
      editor.build(model);
    }
    dirty = true;
  } catch (err) {
    say(`cannot read the fleet: ${describe(err)}`);
  }
}

const banner = document.getElementById("stream-down");
const liveState = document.getElementById("live-state");
connectStream(
  (frame) => {
    applyFrame(model, frame);
    document.body.dataset.frames = model.frames;
    dirty = true;
  },
  (up) => {
    banner.hidden = up;
    document.body.dataset.stream = up ? "up" : "down";
    liveState.textContent = up ? "live" : "stream down";
    liveState.className = `pill ${up ? "ok" : "bad"}`;
    if (up) loadFleet();
  },
);

function draw(now) {
  if (dirty && model.fleet) {
    dirty = false;
    map.render(model, now);
    table.render(model);
  }
  requestAnimationFrame(draw);
}

loadFleet();
requestAnimationFrame(draw);
