#pragma once
// The renderer: an EGL context on OpenGL ES 3.0 and a constant scene uploaded at configure time;
// render(pose, t) draws one frame of every channel into an off-screen framebuffer (FBO) and reads
// it back. Headless, the context is Mesa's surfaceless platform (EGL_MESA_platform_surfaceless,
// llvmpipe without a GPU) or the default display with a pbuffer; on a rig, the same draw goes to
// a window surface (not built here: no display to test it on — see docs/visual.md).
// Construction is configure time (allocates, compiles shaders, throws); render() does GL calls
// and the read-back into a preallocated image (no heap allocation).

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

class Renderer {
 public:
  // Throws EglUnavailable when no EGL display or context can be made, std::runtime_error for a
  // GL failure (shader compile, incomplete framebuffer).
  Renderer(const SceneModel& scene, const VisualDatabase& db, const CameraConfig& camera,
           const Environment& env);
  ~Renderer();
  Renderer(const Renderer&) = delete;
  Renderer& operator=(const Renderer&) = delete;

  // Draws the frame seen from `vehicle` at time t_s and returns it (valid until the next call).
  const Image& render(const Pose& vehicle, double t_s);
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
