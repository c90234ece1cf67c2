# The default fleet: three simulated AR.Drones and a hand-held pointer.
# Every field is documented in shared/fleet.py; `wingman` validates this file
# at start-up and names the line of any mistake.

zenoh:
  mode: client
  connect: [tcp/127.0.0.1:7447]
  router_listen: [tcp/127.0.0.1:7447]
  prefix: wingman

drones:
  # marker_span_m is the length of each drone's formation segment (q1 -> q2):
  # the demo's square behind d1 has L = Lp = Lq = 1.0 m, its trapezoid Lq = 0.6 m.
  - id: d1
    address: 127.0.1.1
    marker_span_m: 1.0
    segment_axis: "+y"
    start: {position: [1.0, 1.5, 0.0], yaw_deg: -80}
  - id: d2
    address: 127.0.1.2
    marker_span_m: 1.0
    segment_axis: "+y"
    start: {position: [-1.0, 3.5, 0.0], yaw_deg: -100}
  - id: d3
    address: 127.0.1.3
    marker_span_m: 0.6
    segment_axis: "+y"
    start: {position: [1.0, 5.0, 0.0], yaw_deg: -85}

bodies:
  - id: pointer
    marker_span_m: 1.0
    segment_axis: "+x"
    start: {position: [0.0, 0.0, 1.0], yaw_deg: 0}

control:
  control_rate_hz: 30
  position_tolerance_m: 0.1
  yaw_tolerance_deg: 3.0
  stale_after_ms: 200
  land_after_s: 5
  min_separation_m: 0.5
  max_chain_depth: 8
