// The bare render + encode loop the streaming benchmark compares the
// delivered frames with: `threads` simulated lab scenes, each rendering its
// head camera (OSMesa, 640x480) and encoding a JPEG as fast as it can, with
// nothing else (no physics, no network). Kept apart from the bots (which
// see only the protocol) in its own small library.
#pragma once

namespace grasplab::bots {

// Frames per second over all threads, measured for `seconds` after the
// scenes were built. threads 1..64, seconds 0.2..60 (clamped). 0 when a
// scene or the renderer cannot be created.
double bare_render_encode_fps(int threads, double seconds, int quality = 75);

}  // namespace grasplab::bots
