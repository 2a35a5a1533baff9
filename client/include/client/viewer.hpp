// client/viewer.hpp — the interactive viewer (`ssdf-client viewer`, a client of ssdfd; docs/architecture.md §9):
// a GLFW window showing the server's colour distance image (legend included)
// for the current camera.
//
// Controls: W/A/S/D move, Q/E down/up, left mouse drag looks around (fly
// navigation); K cycles the kernel, [ / ] halve / double the samples,
// R / F grow / shrink the radius D, T / G raise / lower the threshold by
// 10 mm, P writes a screenshot, Esc quits. The window title shows the
// distance and nearest object under the cursor.
//
// Requests: a camera change submits a new render at once; the server's
// supersede rule (a newer render of the session replaces its queued older
// one) plus at most two renders in flight keep lag from building up while
// moving. Once the camera rests, refinement requests (refine = true,
// min-combined on the server) follow until `refine_rounds` are done.
//
// Scripted mode (tests): `frames` > 0 exits after that many images were
// shown, writing `screenshot` first if given.
#pragma once

#include <client/client.hpp>

#include <string>
#include <vector>

namespace client {

struct ViewerOptions {
  protocol::RenderRequest request;       // initial camera + kernel parameters
  std::vector<protocol::ObjectEntry> objects;  // for the hover read-out (names)
  int frames = 0;                        // > 0: scripted, quit after this many shown images
  std::string screenshot;                // scripted mode: write the last frame here (PNG)
  std::string screenshot_dir = ".";      // P key
  int refine_rounds = 4;
  double move_speed = 2.0;               // metres per second
  bool shade = true;                     // Lambert-shaded colours (client/shade.hpp); false: the flat colour map
};

// Runs until the window closes (or the scripted frames are shown). Throws
// Error(Usage) if no window can be opened (no display), client errors from
// the requests.
void run_viewer(Client& client, const ViewerOptions& options);

}  // namespace client
