// The experimenter's view of one recording: ?playbackPath=<url of the recording>.
import { loadPlayer } from "/static/viewer/player.js";
const path = new URLSearchParams(location.search).get("playbackPath");
const button = document.getElementById("play");
const status = document.getElementById("status");
if (!path) status.textContent = "No recording given (?playbackPath=...).";
else loadPlayer(document.getElementById("viewer"), path).then((player) => {
  status.textContent = `${player.duration.toFixed(1)} s`;
  button.disabled = false;
  button.addEventListener("click", async () => {
    button.disabled = true;
    await player.play((f) => { status.textContent = `${(f * player.duration).toFixed(1)} / ${player.duration.toFixed(1)} s`; });
    button.textContent = "Replay";
    button.disabled = false;
  });
}, (err) => { status.textContent = `The recording could not be loaded: ${err.message}`; });
