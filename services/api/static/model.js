// What the page knows: the fleet, and the latest of everything the stream sent.

export function newModel() {
  return {
    fleet: null, // GET /api/v1/fleet
    drones: new Set(), // fleet drone ids
    assignments: {}, // drone -> FormationAssignment (GET /api/v1/formations)
    poses: new Map(), // body -> BodyPose
    telemetry: new Map(), // drone -> Telemetry
    statuses: new Map(), // drone -> FormationStatus
    goals: [], // GoalOut of every assigned slave
    rates: {}, // drone -> FlightCommands a second
    preview: null, // GoalOut[] of a dry run, until applied or discarded
    frames: 0,
  };
}

export function applyFrame(model, frame) {
  for (const pose of frame.poses) model.poses.set(pose.body, pose);
  for (const t of frame.telemetry) model.telemetry.set(t.drone, t);
  for (const s of frame.statuses) model.statuses.set(s.drone, s);
  if (frame.goals) model.goals = frame.goals;
  if (frame.commands_per_s) model.rates = frame.commands_per_s;
  model.frames += 1;
}

// One word for the colour of a body: tracking, converged, holding, failsafe,
// landing, link-lost, untracked, idle, or body (not a fleet drone).
export function stateOf(id, model) {
  if (!model.drones.has(id)) return "body";
  const pose = model.poses.get(id);
  if (!pose || !pose.tracked) return "untracked";
  const telemetry = model.telemetry.get(id);
  if (telemetry && telemetry.link === "lost") return "link-lost";
  const status = model.statuses.get(id);
  if (!status) return "idle";
  switch (status.state) {
    case "failsafe_hover":
      return "failsafe";
    case "landing":
      return "landing";
    case "holding":
      return "holding";
    case "tracking":
      return status.converged ? "converged" : "tracking";
    default:
      return "idle";
  }
}
