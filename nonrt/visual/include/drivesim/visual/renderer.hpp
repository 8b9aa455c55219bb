#pragma once
// The renderer: an EGL context on OpenGL ES 3.0 and a constant scene uploaded at configure time;
// render(pose, t) draws one frame of every channel into an off-screen framebuffer (FBO) and reads
// it back. Headless, the context is Mesa's surfaceless platform (EGL_MESA_platform_surfaceless,
// llvmpipe without a GPU) or the default display with a pbuffer. On screen (Output::kX11), the
// display is EGL_PLATFORM_X11 on the X server named by $DISPLAY, with a window of the frame's
// size and a window surface: the same FBO is drawn, blitted to the window's back buffer, read
// back from there and presented with eglSwapBuffers (swap interval 1). DRM/KMS and Wayland are
// not built (docs/visual.md).
// Construction is configure time (allocates, compiles shaders, throws); render() does GL calls
// and the read-back into a preallocated image (no heap allocation by drivesim).

#include <cstdint>
#include <memory>
#include <stdexcept>
#include <string>

#include "drivesim/visual/camera.hpp"
#include "drivesim/visual/database.hpp"
#include "drivesim/visual/image.hpp"
#include "drivesim/visual/scene.hpp"

namespace drivesim::visual {

class EglUnavailable : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

// The on-screen output was asked for but its display system cannot be reached (no X server at
// $DISPLAY, no EGL_PLATFORM_X11); the message names $DISPLAY.
class DisplayUnavailable : public EglUnavailable {
 public:
  using EglUnavailable::EglUnavailable;
};

enum class Output {
  kHeadless,  // FBO only (surfaceless or pbuffer): offline frames, tests, no display needed
  kX11,       // and presented in an X11 window (EGL_PLATFORM_X11, eglSwapBuffers)
};

struct OutputOptions {
  Output output = Output::kHeadless;
  std::string title = "drivesim-visual";  // the window's title
  int swap_interval = 1;                  // eglSwapInterval: 1 = one frame per vertical blank
};

class Renderer {
 public:
  // Throws EglUnavailable when no EGL display or context can be made (DisplayUnavailable when
  // the on-screen display cannot be reached), std::runtime_error for a GL failure (shader
  // compile, incomplete framebuffer).
  Renderer(const SceneModel& scene, const VisualDatabase& db, const CameraConfig& camera,
           const Environment& env, const OutputOptions& output = {});
  ~Renderer();
  Renderer(const Renderer&) = delete;
  Renderer& operator=(const Renderer&) = delete;

  // Draws the frame seen from `vehicle` at time t_s and returns it (valid until the next call).
  // On screen, the image is read back from the window's back buffer just before the swap (what
  // is presented), and the call returns after eglSwapBuffers (at the next vertical blank).
  const Image& render(const Pose& vehicle, double t_s);
  bool on_screen() const noexcept;
  std::string output_name() const;           // "headless FBO" or "X11 window 640x480 on :0"
  std::uint64_t presented() const noexcept;  // frames swapped to the window
  bool window_closed() noexcept;             // the window manager asked to close the window
  void set_environment(const Environment& env) noexcept { env_ = env; }
  const CameraConfig& camera() const noexcept { return camera_; }
  std::string gl_renderer() const;  // "llvmpipe (LLVM …)", the GL_VERSION

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
  CameraConfig camera_;
  Environment env_;
  Image image_;
};

}  // namespace drivesim::visual
