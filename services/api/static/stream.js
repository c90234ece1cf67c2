// The API's WebSocket stream (/api/v1/stream), reconnected for ever.
//
// onFrame(frame) gets every frame; onState(up) is told when the stream comes up
// (a frame has arrived on a new socket) and when it goes down (the socket
// closed, or no frame for SILENT_MS while the fleet should be sending poses).

const RATE_HZ = 20;
const SILENT_MS = 3000;
const RETRY_MIN_MS = 250;
const RETRY_MAX_MS = 2000;

export function connectStream(onFrame, onState) {
  let retryMs = RETRY_MIN_MS;
  let up = false;
  let lastFrame = 0;
  let socket = null;

  const setUp = (value) => {
    if (value !== up) {
      up = value;
      onState(up);
    }
  };

  const open = () => {
    const scheme = location.protocol === "https:" ? "wss" : "ws";
    socket = new WebSocket(`${scheme}://${location.host}/api/v1/stream?rate_hz=${RATE_HZ}`);
    socket.onmessage = (event) => {
      lastFrame = performance.now();
      retryMs = RETRY_MIN_MS;
      setUp(true);
      onFrame(JSON.parse(event.data));
    };
    socket.onclose = () => {
      setUp(false);
      setTimeout(open, retryMs);
      retryMs = Math.min(retryMs * 2, RETRY_MAX_MS);
    };
    socket.onerror = () => socket.close();
  };

  // The API sends a frame only when something changed: silence means no data.
  setInterval(() => {
    if (up && performance.now() - lastFrame > SILENT_MS) setUp(false);
  }, 500);

  open();
  onState(false);
}
