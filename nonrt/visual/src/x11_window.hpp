#pragma once
// A top-level X11 window for the on-screen renderer (EGL_PLATFORM_X11). Private to
// drivesim_visual: the X headers stay in x11_window.cpp (their macros, None, Status, Success…,
// clash with Eigen and the rest of the renderer).

#include <memory>
#include <string>

namespace drivesim::visual::detail {

class X11Window {
 public:
  // Opens the X display named by $DISPLAY; throws DisplayUnavailable (naming $DISPLAY) when
  // no X server is reachable.
  X11Window();
  ~X11Window();
  X11Window(const X11Window&) = delete;
  X11Window& operator=(const X11Window&) = delete;

  void* native_display() const noexcept;  // Display*, for eglGetPlatformDisplay
  std::string display_name() const;       // ":99"

  // Creates and maps a w × h window of the given X visual (EGL_NATIVE_VISUAL_ID of the chosen
  // config) and waits until it is mapped. Throws std::runtime_error.
  void create(unsigned long visual_id, int w, int h, const std::string& title);
  void* native_window() noexcept;  // &Window, for eglCreatePlatformWindowSurface

  // Drains the event queue (no blocking); true once the window manager asked to close it.
  bool poll_closed() noexcept;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace drivesim::visual::detail
